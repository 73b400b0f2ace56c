frames: 30
plugin_errors: 0
trajectory.ate_rmse_m: 0.012784893939456601

frames: 30
plugin_errors: 0
trajectory.ate_rmse_m: 0.011421495313674406

frames: 20
plugin_errors: 0
trajectory.ate_rmse_m: 0.012279064519493014

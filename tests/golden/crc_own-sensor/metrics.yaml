frames: 30
plugin_errors: 0
trajectory.ate_rmse_m: 0.010515076982670376

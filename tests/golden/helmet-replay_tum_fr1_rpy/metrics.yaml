frames: 40
plugin_errors: 0
trajectory.ate_rmse_m: 0.014082467854608847
trajectory.rpe_rot_deg_s: 2.029674597248163
trajectory.rpe_trans_m_s: 0.03817075857470071

frames: 40
plugin_errors: 0
trajectory.ate_rmse_m: 0.007901670315894555
trajectory.rpe_rot_deg_s: 0.3921187957635755
trajectory.rpe_trans_m_s: 0.024655538413725895

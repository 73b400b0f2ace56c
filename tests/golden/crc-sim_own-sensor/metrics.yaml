frames: 40
plugin_errors: 0
trajectory.ate_rmse_m: 0.004674337860300288
trajectory.rpe_rot_deg_s: 0.18364030528254782
trajectory.rpe_trans_m_s: 0.012009831642092851

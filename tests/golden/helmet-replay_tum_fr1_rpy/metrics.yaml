frames: 40
plugin_errors: 0
trajectory.ate_rmse_m: 0.01121735069747073
trajectory.rpe_rot_deg_s: 1.8858849147319414
trajectory.rpe_trans_m_s: 0.028646983883243153

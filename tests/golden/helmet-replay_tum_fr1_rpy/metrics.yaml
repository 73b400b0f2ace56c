frames: 40
plugin_errors: 0
trajectory.ate_rmse_m: 0.008856441773273153
trajectory.rpe_rot_deg_s: 1.7939576114682667
trajectory.rpe_trans_m_s: 0.018856409955576945

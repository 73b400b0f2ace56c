# Tolerances of `navaid regress`: fnmatch pattern over metric names -> {abs, rel};
# a value passes when |value - golden| <= abs + rel * |golden|; the longest pattern wins.
frames: {abs: 0}
plugin_errors: {abs: 0}
"trajectory.ate_rmse_m": {abs: 0.003}
"trajectory.rpe_trans_m_s": {abs: 0.004}
"trajectory.rpe_rot_deg_s": {abs: 0.3}
"*.iou_median": {abs: 0.02}
"*.iou_min": {abs: 0.05}
"*.unsafe_p99": {abs: 0.005}
"*_err_deg_median": {abs: 0.3}
"*_err_deg_max": {abs: 1.0}
"*.frames_scored": {abs: 0}
"phosphene.*.changed": {abs: 0.002}

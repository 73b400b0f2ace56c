# The helmet prosthesis of Pérez-Yus, Bermudez-Cameo, Lopez-Nicolas, Guerrero (2017),
# "Depth and motion cues with phosphene patterns for prosthetic vision".
# Device: Asus Xtion Pro Live on the head (OpenNI2), 640x480 RGB-D at 30 Hz.
# Paper parameters: dense RGB-D odometry (§3.1, ref [19]); Manhattan frame and floor (§3.2);
# free-space polygon with obstacles up to head height + 0.5 m, 0.10 m voxels (§3.3), cut where the
# floor lies deeper than the Xtion's 4.5 m depth range (a line across the view, ~4.2 m ahead) instead
# of the paper's 10 m rays (no ray is checked beyond what is sensed);
# guidance: the Manhattan direction the user walks along, around obstacles (§4, §5.2);
# phosphenes N_p = 1862, virtual focal length f = 525 px, 3 intensity levels (§4, §5.2).
name: helmet-prosthesis
description: head-mounted Xtion, dense odometry, Manhattan floor, free space, 1862 phosphenes
sensor: {plugin: openni2, uri: any, width: 640, height: 480, fps: 30}
estimators:
  - {plugin: dense-odometry}
scene:
  - {plugin: manhattan-floor}
  - {plugin: free-space, voxel_m: 0.10, sensed_depth_m: 4.5}
  - {plugin: guidance, priority: [manhattan]}    # the front vanishing point as the moving direction (§4)
outputs:
  - {plugin: phosphene, mode: chess-floor, phosphenes: 1862, focal_px: 525, levels: 3, sinks: [mp4, stream]}
run: {mode: realtime}

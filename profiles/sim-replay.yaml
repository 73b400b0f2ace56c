name: sim-replay
description: >
  The sim sensor alone (demo): a head-mounted RGB-D camera walking once around the loop of the
  built-in `corridor` scene, with exact ground truth written to groundtruth.tum. Try
  `--set sensor.scene=office`, `--set sensor.mode=tof` or `--set sensor.trajectory=turn`.
sensor:
  plugin: sim
  scene: corridor
  seed: 0
  trajectory: loop
  mode: rgbd
  fps: 30
  speed: 1.0
  camera_height: 1.65
  pitch_deg: 15
run:
  mode: offline

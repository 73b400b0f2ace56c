# The helmet pipeline in simulation: the `sim` sensor's head-mounted RGB-D camera (640x480, f 525,
# 1.65 m, 15 deg down, Kinect-like noise) walking the built-in corridor, with ground truth for
# every scene field. The paper's parameters as in helmet-prosthesis.yaml; the first output is the
# phosphene renderer (N_p = 1862, f = 525 px, 3 levels), writing phosphenes.mp4; truth-metrics
# scores free space, floor and Manhattan frame against the sim's truth.
extends: helmet-prosthesis.yaml
name: helmet-sim
description: the helmet pipeline on the simulated corridor walk, scored against ground truth
sensor: {plugin: sim, scene: corridor, trajectory: straight, seed: 0, prerender: true}
outputs:
  - {plugin: phosphene, mode: chess-floor, phosphenes: 1862, focal_px: 525, levels: 3, sinks: [mp4]}
  - {plugin: truth-metrics}
# Realtime on 2 cores: the walk is rendered when the sensor opens (a camera costs the host nothing).
run: {mode: realtime}

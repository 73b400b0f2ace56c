# The helmet pipeline on the recording that ships in recordings/ (TUM RGB-D fr1/rpy, CC BY 4.0):
# every frame offline, phosphenes and the research panel written as MP4 into the run folder.
# Paths are relative to the working directory (run from the project root).
extends: helmet-prosthesis.yaml
name: helmet-replay
description: the helmet pipeline replayed offline on the bundled TUM fr1/rpy recording
sensor: {plugin: recording, path: recordings/tum_fr1_rpy.mcap}
outputs:
  - {plugin: phosphene, mode: chess-floor, phosphenes: 1862, focal_px: 525, levels: 3, sinks: [mp4, panel-mp4]}
run: {mode: offline}

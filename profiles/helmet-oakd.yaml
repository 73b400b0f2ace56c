# The helmet pipeline on a Luxonis OAK-D (depthai v3: colour + stereo depth aligned to colour,
# IMU when present) instead of the Xtion; the paper's parameters otherwise (see helmet-prosthesis).
extends: helmet-prosthesis.yaml
name: helmet-oakd
description: helmet pipeline on an OAK-D camera
sensor: {plugin: depthai}

# The Co-Robotic Cane of Ye, Hong, Qian, Zhang, Mai, Guo (2016), "Co-Robotic Cane: A New Robotic
# Navigation Aid for the Visually Impaired".
# Device: SwissRanger SR4000 time-of-flight camera on the cane (176x144, 30 MHz modulation, up to
# 54 frames/s); the tip's microcontroller on a serial port.
# Paper parameters: VRO-FICP egomotion with bootstrap uncertainty and pose-graph optimisation
# (§IV); free space for obstacles; NCC-RANSAC planes and the 8-GMM object recogniser (§V, Table II:
# stairways, doorways, hallways, tables, monitors, boxes, walls, ground), its doorways and first
# stairs as waypoints for guidance; speech; the active rolling tip with the kinematics
# psi = alpha r / (C L cos theta), yaw rate limited to 30 deg/s, slip |S| > 2 deg/s -> passive (§II).
name: crc
description: SR4000 on the cane, VRO-FICP + PGO, free space, GMM object recognition, speech and the rolling tip
sensor: {plugin: sr4000, connection: usb, modulation_mhz: 30, integration_ms: 3.3, min_confidence: 0.3}
estimators:
  - {plugin: vro-ficp, pose_graph: true}
scene:
  - {plugin: manhattan-floor}
  - {plugin: free-space}
  - {plugin: gmm-recognizer}    # the shipped model (trained on sim ToF scenes: `navaid gmm train`)
  - {plugin: guidance}          # floorplan wayfinding when a floorplan is given (§VII), else Manhattan
outputs:
  - {plugin: rolling-tip, port: /dev/ttyUSB0, baudrate: 115200, max_yaw_rate_deg_s: 30, slip_threshold_deg_s: 2}
  - {plugin: speech}
run: {mode: realtime}

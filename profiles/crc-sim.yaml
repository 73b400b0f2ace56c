# The CRC pipeline in simulation: the `sim` sensor in ToF mode (SR4000-like 176x144 amplitude,
# confidence and XYZ) on a cane (camera 0.8 m above the floor, pitched 25 deg down) walking the
# corridor. The rolling tip talks to the cane emulator: start `navaid cane-emulator` and pass the
# port it prints: `navaid run profiles/crc-sim.yaml --set outputs.0.port=/dev/pts/N`.
# Speech writes WAV files into the run folder instead of the audio device. Pixels below confidence 0.3
# are dropped as crc.yaml's sr4000 does (far walls wrapped past the 5 m ambiguity range come back
# near the cane with low confidence).
extends: crc.yaml
name: crc-sim
description: the CRC pipeline on the simulated corridor in ToF mode, tip against the cane emulator
sensor: {plugin: sim, scene: corridor, mode: tof, camera_height: 0.8, pitch_deg: 25, fps: 30, min_confidence: 0.3, prerender: true}
outputs:
  - {plugin: rolling-tip, port: /dev/null, max_yaw_rate_deg_s: 30, slip_threshold_deg_s: 2}
  - {plugin: speech, wav_dir: speech}
# Realtime on 2 cores: the walk is rendered when the sensor opens (the SR4000 costs the host nothing);
# the recogniser, the stage that spends most time in Python, runs in a process of its own, and three
# frames may be in flight so that the stages overlap (crc-sim has a throughput bar, no latency bar).
run: {mode: realtime, processes: [gmm-recognizer], in_flight: 3}

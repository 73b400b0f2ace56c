# The replays `navaid regress --all` runs: every shipped profile on the recordings it is checked on,
# with the outputs that need hardware replaced by file sinks (phosphene PNG frames, speech WAVs) or
# left to fall back safely (the rolling tip without a cane stays passive). `profile` as a recording
# keeps the profile's own sensor (the simulator, OpenNI2's Dummy device); a device profile whose
# sensor has no recording here gets the simulator through `set`.
golden: tests/golden
cases:
  - profile: profiles/helmet-prosthesis.yaml
    recordings: [recordings/tum_fr1_rpy.mcap]
    max_frames: 30
    set: ["outputs.0.sinks=[png]"]
  - profile: profiles/helmet-replay.yaml
    recordings: [recordings/tum_fr1_rpy.mcap]
    max_frames: 40
    set: ["outputs.0.sinks=[png]"]
  - profile: profiles/helmet-oakd.yaml
    recordings: [recordings/tum_fr1_rpy.mcap]
    max_frames: 20
    set: ["outputs.0.sinks=[png]"]
  - profile: profiles/helmet-sim.yaml
    recordings: [profile]
    max_frames: 40
    set: ["outputs.0.sinks=[png]"]
  - profile: profiles/sim-replay.yaml
    recordings: [profile]
    max_frames: 30
  - profile: profiles/crc.yaml
    recordings: [profile]
    max_frames: 30
    set:
      - "sensor={plugin: sim, scene: office, mode: tof, camera_height: 0.8, pitch_deg: 25}"
      - "outputs.0.port=/dev/null"
      - "outputs.1.wav_dir=speech"
  - profile: profiles/crc-sim.yaml
    recordings: [profile]
    max_frames: 40
    set: ["outputs.1.wav_dir=speech"]
  - profile: profiles/openni2-dummy.yaml
    recordings: [profile]
    max_frames: 30

# The replays `navaid regress --all` runs: each shipped profile on the recordings it is checked on,
# with the outputs that need hardware replaced by file sinks (phosphene PNG frames, speech WAVs) or
# left to fall back safely (the rolling tip without a cane stays passive). `profile` as a recording
# keeps the profile's own sensor (the simulator).
golden: tests/golden
cases:
  - profile: profiles/helmet-replay.yaml
    recordings: [recordings/tum_fr1_rpy.mcap]
    max_frames: 40
    set: ["outputs.0.sinks=[png]"]
    image_every: 10
  - profile: profiles/helmet-sim.yaml
    recordings: [profile]
    max_frames: 40
    set: ["outputs.0.sinks=[png]"]
    image_every: 10
  - profile: profiles/crc-sim.yaml
    recordings: [profile]
    max_frames: 40
    set: ["outputs.1.wav_dir=speech"]

# The replays `navaid regress --all` runs: each shipped profile on the recordings it is checked on,
# with the outputs that need hardware replaced by file sinks or emulators.
golden: tests/golden
cases:
  - profile: profiles/helmet-replay.yaml
    recordings: [recordings/tum_fr1_rpy.mcap]
    max_frames: 40
    set: ["outputs.0.sinks=[png]"]
    image_every: 10

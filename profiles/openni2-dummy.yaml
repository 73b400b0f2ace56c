# Demo: OpenNI2's Dummy device (the real OpenNI2 driver stack, synthetic 320×240 depth and colour
# at 30 Hz), sensor only, paced by the device.
#   navaid run profiles/openni2-dummy.yaml --max-frames 300
name: openni2-dummy
sensor: {plugin: openni2, uri: Dummy, width: 320, height: 240, fps: 30}
run: {mode: realtime}

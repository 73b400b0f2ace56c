"""A scene plugin for the relay tests: the CRC-32 of each frame's colour and depth bytes, so a
test can prove that frames cross the link bit-exact."""

from __future__ import annotations

import zlib

from navaid import PluginConfig, Scene, hookimpl


class FrameChecksum(Scene):
    """CRC-32 of the colour and depth bytes of each frame."""

    name = "frame-checksum"
    Config = PluginConfig
    needs = ("color", "depth")
    provides = ("checksum.crc32",)

    def process(self, state):
        crc = zlib.crc32(state.frame.color.tobytes())
        return {"checksum.crc32": zlib.crc32(state.frame.depth.tobytes(), crc)}


@hookimpl
def navaid_register_plugins(register):
    register(FrameChecksum)

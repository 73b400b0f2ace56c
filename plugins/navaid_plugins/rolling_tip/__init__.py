"""Output plugin ``rolling-tip`` and the ``navaid cane-emulator`` command (CRC paper §II).

Modules: :mod:`.protocol` (framing, CRC-16/CCITT-FALSE, messages, stream decoder),
:mod:`.kinematics` (ψ = α r / (C L cos θ), pitch and yaw rate from the IMU), :mod:`.intent`
(slip-based human-intent detection, keypad), :mod:`.controller` (mode selection and steering),
:mod:`.link` (pyserial link and reader thread), :mod:`.output` (the plugin), and the reference
firmware: :mod:`.cane_model`, :mod:`.firmware`, :mod:`.emulator`. The protocol is specified in
``docs/cane-protocol.md``.
"""

from __future__ import annotations

from navaid import hookimpl

from .output import RollingTipConfig, RollingTipOutput

__all__ = ["RollingTipOutput", "RollingTipConfig"]


@hookimpl
def navaid_register_plugins(register):
    register(RollingTipOutput)


@hookimpl
def navaid_register_commands(cli):
    from .emulator import cane_emulator_command

    cli.add_command(cane_emulator_command)

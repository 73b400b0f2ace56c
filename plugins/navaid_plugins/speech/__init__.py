"""Output plugin ``speech``: spoken feedback with espeak-ng (see :mod:`.output`).

Modules: :mod:`.messages` (phrases from the state, priorities), :mod:`.policy` (de-duplication,
staleness, interruption), :mod:`.synth` (espeak-ng), :mod:`.output` (the plugin and its worker).
"""

from __future__ import annotations

from navaid import hookimpl

from .messages import Message, Priority
from .output import SpeechConfig, SpeechOutput

__all__ = ["SpeechOutput", "SpeechConfig", "Message", "Priority"]


@hookimpl
def navaid_register_plugins(register):
    register(SpeechOutput)

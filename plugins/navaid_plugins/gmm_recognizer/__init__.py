"""Scene plugin ``gmm-recognizer``: NCC-RANSAC planes and GMM object recognition (Ye et al. 2016, §V).

Modules: :mod:`.cloud` (organised cloud, normals), :mod:`.ncc_ransac` (plane segmentation),
:mod:`.up` (up direction, level frame, ground), :mod:`.patches` (patches and their Basic
Features), :mod:`.llf` (the 9 LLF matrices), :mod:`.hlf` (the 6 HLFs, HLF vectors, Q_1…Q_6),
:mod:`.gmm` (the GMM plane classifier), :mod:`.clustering` (recursive plane clustering),
:mod:`.recognizer` (the pipeline of Fig. 5), :mod:`.plugin` (the scene plugin), :mod:`.model`
(the model file; ``model.json`` ships), :mod:`.dataset`, :mod:`.training`, :mod:`.evaluation`
(Table II) and :mod:`.cli` (``navaid gmm train|eval``); :mod:`.scenes` draws the sim training
and test scenes. See ``docs/gmm.md``.
"""

from __future__ import annotations

from navaid import hookimpl

__all__ = ["GmmRecognizer"]


def __getattr__(name: str):
    if name == "GmmRecognizer":
        from .plugin import GmmRecognizer

        return GmmRecognizer
    raise AttributeError(name)


@hookimpl
def navaid_register_plugins(register):
    from .plugin import GmmRecognizer

    register(GmmRecognizer)


@hookimpl
def navaid_register_commands(cli):
    from .cli import gmm_group

    cli.add_command(gmm_group)

"""Estimator plugin ``vro-ficp``: VRO-FICP egomotion and pose-graph optimisation of the
Co-Robotic Cane (Ye et al. 2016, §IV), for the SR4000 and for any RGB-D camera.

Modules: :mod:`.view` (filtered intensity and range), :mod:`.features` (SIFT, ratio test),
:mod:`.vro` (RANSAC + Arun SVD), :mod:`.ficp` (point-to-plane ICP in the features' convex hull),
:mod:`.uncertainty` (bootstrap Ω), :mod:`.motion` (one VRO-FICP estimate), :mod:`.pose_graph`
(GTSAM iSAM2 / Levenberg–Marquardt), :mod:`.estimator` (the plugin), :mod:`.table` (the paper's
Table I and ``navaid vro table1``).
"""

from navaid import hookimpl

from .estimator import VroFicpConfig, VroFicpEstimator

__all__ = ["VroFicpEstimator", "VroFicpConfig"]


@hookimpl
def navaid_register_plugins(register):
    register(VroFicpEstimator)


@hookimpl
def navaid_register_commands(cli):
    from .table import vro_group

    cli.add_command(vro_group)

"""Estimator plugin ``dense-odometry``: dense RGB-D visual odometry with photometric and
inverse-depth residuals (Gutiérrez-Gómez, Mayol-Cuevas, Guerrero, ICRA 2015), the helmet paper's
odometry (Pérez-Yus et al. 2017, §3.1, ref. [19]).

Modules: :mod:`.pyramid` (intensity / inverse-depth pyramids, undistortion), :mod:`.residuals`
(residuals, Jacobians, Student-t weights; numba), :mod:`.solver` (coarse-to-fine LM on SE(3)),
:mod:`.keyframe` (pixel selection, keyframe policy), :mod:`.tracker` (motion prior, tracking loss),
:mod:`.plugin` (the navaid estimator).
"""

from navaid import hookimpl

from .plugin import DenseOdometry, DenseOdometryConfig

__all__ = ["DenseOdometry", "DenseOdometryConfig"]


@hookimpl
def navaid_register_plugins(register):
    register(DenseOdometry)

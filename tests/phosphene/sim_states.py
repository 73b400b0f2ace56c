"""States from the ``sim`` sensor's ground truth, standing in for the scene plugins.

:func:`truth_state` fills ``world_from_camera``, ``floor``, ``free_space`` and ``obstacles`` from
``frame.truth`` (the sim contract), so the phosphene modes can be checked on rendered frames
without the estimators and scene plugins.
"""

from __future__ import annotations

import numpy as np

from navaid import Floor, Frame, FreeSpace, Obstacle, RunContext, State


def sim_frames(scene: str, indices: list[int], seed: int = 0) -> dict[int, Frame]:
    """Noise-free frames ``indices`` of the sim's straight walk through ``scene``."""
    from navaid_plugins.sim import SimConfig, SimSensor

    sensor = SimSensor(SimConfig(scene=scene, seed=seed, frames=max(indices) + 1, noise=False), RunContext())
    sensor.open()
    try:
        frames = {}
        while (frame := sensor.read()) is not None:
            if frame.index in indices:
                frames[frame.index] = frame
        return frames
    finally:
        sensor.close()


def truth_state(frame: Frame) -> State:
    truth = frame.truth
    T = np.asarray(truth["world_from_camera"], dtype=np.float64)
    T_cam_abs = np.linalg.inv(T)
    state = State(frame)
    state.world_from_camera = T
    plane_cam = np.asarray(truth["floor_plane_camera"], dtype=np.float64)
    state.floor = Floor(plane_camera=plane_cam, inlier_ratio=1.0, plane_abs=np.linalg.inv(T_cam_abs).T @ plane_cam)
    poly = np.asarray(truth["free_space_abs"], dtype=np.float64)
    plane_abs = state.floor.plane_abs
    z = -(plane_abs[0] * poly[:, 0] + plane_abs[1] * poly[:, 1] + plane_abs[3]) / plane_abs[2]
    poly_cam = np.column_stack([poly, z, np.ones(len(poly))]) @ T_cam_abs.T
    state.free_space = FreeSpace(polygon_abs=poly, polygon_camera=poly_cam[:, :3])
    obstacles = []
    for ob in truth["obstacles"]:
        foot = np.asarray(ob["footprint_abs"], dtype=np.float64)
        centre = np.append(foot.mean(axis=0), ob["z_min"] + ob["height"] / 2)
        rel = centre[:2] - T[:2, 3]
        obstacles.append(
            Obstacle(
                centroid_camera=T_cam_abs[:3, :3] @ centre + T_cam_abs[:3, 3],
                footprint_abs=foot,
                height=float(ob["z_min"] + ob["height"]),
                distance=float(np.hypot(*rel)),
                bearing=float(np.arctan2(rel[1], rel[0])),
            )
        )
    state.obstacles = obstacles
    return state

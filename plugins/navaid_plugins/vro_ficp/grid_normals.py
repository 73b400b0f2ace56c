"""Surface normals of an organised point image on a pixel grid, in one compiled pass (numba).

A sample at pixel (r, c) of a grid of step s has the normal du × dv of its neighbours'
differences du = P(r, c+s) − P(r, c−s), dv = P(r+s, c) − P(r−s, c), turned to face the camera.
It is kept only when the centre and its four neighbours are valid, no neighbour's range differs
from the centre's by more than ``edge_fraction``·s of it (a depth edge: the normal would be
meaningless), and the centre lies within 25 % of the neighbours' spacing of their plane (not a
crease: a room corner or a box edge).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["grid_normals"]


@numba.njit(cache=True, nogil=True)
def grid_normals(
    rays: np.ndarray, scale: np.ndarray, valid: np.ndarray, step: int, edge_fraction: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points, normals, ok) of the grid cells (i, j) at pixel rows s + s·i < H − s and columns
    s + s·j < W − s: camera-frame points rays·scale (rows × cols × 3, float64, m), unit normals
    facing the camera (rows × cols × 3) and which cells passed the checks (rows × cols bool)."""
    s = step
    h, w = valid.shape
    rows = max(0, (h - s - 1) // s)
    cols = max(0, (w - s - 1) // s)
    points = np.zeros((rows, cols, 3))
    normals = np.zeros((rows, cols, 3))
    ok = np.zeros((rows, cols), dtype=np.bool_)
    nb = np.empty((4, 3))
    nb_at = ((0, 1), (0, -1), (1, 0), (-1, 0))
    for i in range(rows):
        r = s + s * i
        for j in range(cols):
            c = s + s * j
            for k in range(3):
                points[i, j, k] = np.float64(rays[r, c, k]) * np.float64(scale[r, c])
            if not valid[r, c]:
                continue
            pc = points[i, j]
            rc = np.sqrt(pc[0] * pc[0] + pc[1] * pc[1] + pc[2] * pc[2])
            good = True
            for m in range(4):
                rr = r + s * nb_at[m][0]
                cc = c + s * nb_at[m][1]
                if not valid[rr, cc]:
                    good = False
                    break
                for k in range(3):
                    nb[m, k] = np.float64(rays[rr, cc, k]) * np.float64(scale[rr, cc])
                rn = np.sqrt(nb[m, 0] ** 2 + nb[m, 1] ** 2 + nb[m, 2] ** 2)
                if abs(rn - rc) > edge_fraction * s * rc:
                    good = False
                    break
            if not good:
                continue
            du0, du1, du2 = nb[0, 0] - nb[1, 0], nb[0, 1] - nb[1, 1], nb[0, 2] - nb[1, 2]
            dv0, dv1, dv2 = nb[2, 0] - nb[3, 0], nb[2, 1] - nb[3, 1], nb[2, 2] - nb[3, 2]
            n0 = du1 * dv2 - du2 * dv1
            n1 = du2 * dv0 - du0 * dv2
            n2 = du0 * dv1 - du1 * dv0
            norm = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            if norm <= 1e-9:
                continue
            n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
            spacing = (np.sqrt(du0 * du0 + du1 * du1 + du2 * du2) + np.sqrt(dv0 * dv0 + dv1 * dv1 + dv2 * dv2)) / 4.0
            off = 0.0
            for k, nk in ((0, n0), (1, n1), (2, n2)):
                off += nk * (pc[k] - (nb[0, k] + nb[1, k] + nb[2, k] + nb[3, k]) / 4.0)
            if abs(off) > 0.25 * spacing:
                continue
            if n0 * pc[0] + n1 * pc[1] + n2 * pc[2] > 0:
                n0, n1, n2 = -n0, -n1, -n2
            normals[i, j, 0] = n0
            normals[i, j, 1] = n1
            normals[i, j, 2] = n2
            ok[i, j] = True
    return points, normals, ok

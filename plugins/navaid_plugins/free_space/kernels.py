"""Compiled loops of the free-space plugin (numba, ``nogil``: the other pipeline stages run while
they do).

Each kernel is the loop form of NumPy code that built large temporaries or called NumPy many
times per frame; the arithmetic is the same operation for operation, so the results are the
same to the last bit, except sums (centroids, means), which add in input order where NumPy's
pairwise summation may differ in the last bit. :func:`load_kernels` compiles them (or loads
numba's on-disk cache) when the plugin opens.

* :func:`ray_distances`: distance along each ray to the nearest segment (polygon step (b)).
* :func:`segment_crossings`: crossing points of pairs of segments (polygon step (a)).
* :func:`simplify_ring`: drop near-duplicate and collinear vertices of the polygon.
* :func:`voxel_centroids`: the voxel-grid filter.
* :func:`group_extents`, :func:`group_means`: per-group minima, maxima and means.
* :func:`grid_rays`, :func:`valid_mask_u8`: the depth grid (a point per pixel cell) and its rays, the
  valid-pixel mask.
* :func:`percentile75_exceeds`: the "camera sees past this point" test of a depth patch.
* :func:`drop_edge_mask`: the column scan that finds where the floor ends at a drop.
* :func:`label_cells`: connected components of integer cells (the Euclidean clustering and the
  splitting of planes into pieces), numbered as ``scipy.ndimage.label`` numbers them.
* :func:`group_voxels`: the vertical-plane search and Euclidean clustering of the obstacle voxels.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = [
    "ray_distances", "segment_crossings", "simplify_ring", "voxel_centroids", "group_extents", "group_means", "label_cells",
    "group_voxels", "grid_rays", "valid_mask_u8", "percentile75_exceeds", "drop_edge_mask", "load_kernels",
]


@numba.njit(cache=True, nogil=True)
def ray_distances(origin, directions, starts, ends, max_range):
    """Distance (m) from ``origin`` (2,) along each unit direction (r, 2) to the nearest of the
    segments ``starts`` → ``ends`` (s, 2) it meets ahead, capped at ``max_range``."""
    dist = np.full(len(directions), max_range)
    for s in range(len(starts)):
        ex, ey = ends[s, 0] - starts[s, 0], ends[s, 1] - starts[s, 1]
        wx, wy = starts[s, 0] - origin[0], starts[s, 1] - origin[1]
        for r in range(len(directions)):
            dx, dy = directions[r, 0], directions[r, 1]
            denom = dx * ey - dy * ex  # d × e
            if not abs(denom) > 1e-12:
                continue
            t = (wx * ey - wy * ex) / denom  # (w × e)/(d × e)
            u = (wx * dy - wy * dx) / denom  # (w × d)/(d × e)
            if t > 1e-9 and u >= -1e-9 and u <= 1 + 1e-9 and t < dist[r]:
                dist[r] = t
    return dist


@numba.njit(cache=True, nogil=True)
def segment_crossings(starts, ends):
    """Points (k, 2) where two of the segments ``starts`` → ``ends`` (s, 2) cross strictly inside
    both, pairs (i < j) in row-major order."""
    n = len(starts)
    out = np.empty((n * (n - 1) // 2, 2))
    k = 0
    for i in range(n):
        ex_i, ey_i = ends[i, 0] - starts[i, 0], ends[i, 1] - starts[i, 1]
        for j in range(i + 1, n):
            ex_j, ey_j = ends[j, 0] - starts[j, 0], ends[j, 1] - starts[j, 1]
            wx, wy = starts[j, 0] - starts[i, 0], starts[j, 1] - starts[i, 1]
            denom = ex_i * ey_j - ey_i * ex_j
            if not abs(denom) > 1e-12:
                continue
            t = (wx * ey_j - wy * ex_j) / denom
            u = (wx * ey_i - wy * ex_i) / denom
            if t > 0 and t < 1 and u > 0 and u < 1:
                out[k, 0] = starts[i, 0] + t * ex_i
                out[k, 1] = starts[i, 1] + t * ey_i
                k += 1
    return out[:k]


@numba.njit(cache=True, nogil=True)
def simplify_ring(poly, tol, max_passes):
    """Drop the vertices of the closed ring ``poly`` (n, 2) closer than ``tol`` (m) to the vertex
    before them (and the last one when it is that close to the first), then, in up to
    ``max_passes`` passes, the vertices on the straight segment between their neighbours; a
    vertex whose predecessor was found collinear in the same pass stays (their tests used each
    other); the first vertex always stays."""
    n = len(poly)
    keep = np.zeros(n, np.bool_)
    keep[0] = True
    for i in range(1, n):
        dx, dy = poly[i, 0] - poly[i - 1, 0], poly[i, 1] - poly[i - 1, 1]
        keep[i] = np.sqrt(dx * dx + dy * dy) > tol
    pts = poly[keep]
    if len(pts) > 1:
        dx, dy = pts[-1, 0] - pts[0, 0], pts[-1, 1] - pts[0, 1]
        if np.sqrt(dx * dx + dy * dy) <= tol:
            pts = pts[:-1]
    for _ in range(max_passes):
        m = len(pts)
        if m <= 3:
            break
        collinear = np.zeros(m, np.bool_)
        for i in range(1, m):
            p, q = i - 1, (i + 1) % m
            ax, ay = pts[i, 0] - pts[p, 0], pts[i, 1] - pts[p, 1]
            bx, by = pts[q, 0] - pts[i, 0], pts[q, 1] - pts[i, 1]
            cross = ax * by - ay * bx
            scale = np.sqrt(ax * ax + ay * ay) * np.sqrt(bx * bx + by * by) + 1e-12
            collinear[i] = abs(cross) / scale < 1e-9 and ax * bx + ay * by > 0
        drop = np.zeros(m, np.bool_)
        for i in range(1, m):
            drop[i] = collinear[i] and not collinear[i - 1]
        if not drop.any():
            break
        pts = pts[~drop]
    return pts


@numba.njit(cache=True, nogil=True)
def voxel_centroids(points, size):
    """Centroids (m, 3) of the points (n ≥ 1, 3) in each cubic voxel of edge ``size`` (m), voxels
    in the order of their flat key on the points' bounding grid, and the voxel index (n,) of every
    point; each voxel's points are summed in their input order."""
    n = len(points)
    keys = np.empty((n, 3), np.int64)
    for i in range(n):
        for a in range(3):
            keys[i, a] = np.int64(np.floor(points[i, a] / size))
    lo0, lo1, lo2 = keys[:, 0].min(), keys[:, 1].min(), keys[:, 2].min()
    d0, d1, d2 = keys[:, 0].max() - lo0 + 1, keys[:, 1].max() - lo1 + 1, keys[:, 2].max() - lo2 + 1
    flat = np.empty(n, np.int64)
    for i in range(n):
        flat[i] = ((keys[i, 0] - lo0) * d1 + (keys[i, 1] - lo1)) * d2 + (keys[i, 2] - lo2)
    # the stable order of the keys: a counting sort when the grid is small, else a merge sort
    if d0 * d1 * d2 <= 8 * n + (1 << 20):
        start = np.zeros(d0 * d1 * d2 + 1, np.int64)
        for i in range(n):
            start[flat[i] + 1] += 1
        for f in range(d0 * d1 * d2):
            start[f + 1] += start[f]
        order = np.empty(n, np.int64)
        for i in range(n):
            order[start[flat[i]]] = i
            start[flat[i]] += 1
    else:
        order = np.argsort(flat, kind="mergesort")
    sums = np.zeros((n, 3))
    counts = np.zeros(n, np.int64)
    voxel_of = np.empty(n, np.int64)
    v = -1
    for k in range(n):
        i = order[k]
        if k == 0 or flat[i] != flat[order[k - 1]]:
            v += 1
        for a in range(3):
            sums[v, a] += points[i, a]
        counts[v] += 1
        voxel_of[i] = v
    centroids = np.empty((v + 1, 3))
    for j in range(v + 1):
        for a in range(3):
            centroids[j, a] = sums[j, a] / counts[j]
    return centroids, voxel_of


@numba.njit(cache=True, nogil=True)
def group_extents(values, group, n_groups):
    """Per group (``group`` (m,) in 0 … n_groups − 1, −1: none) the minimum and maximum (n_groups,
    k) of the rows of ``values`` (m, k)."""
    k = values.shape[1]
    lo = np.full((n_groups, k), np.inf)
    hi = np.full((n_groups, k), -np.inf)
    for i in range(len(group)):
        g = group[i]
        if g < 0:
            continue
        for a in range(k):
            v = values[i, a]
            if v < lo[g, a]:
                lo[g, a] = v
            if v > hi[g, a]:
                hi[g, a] = v
    return lo, hi


@numba.njit(cache=True, nogil=True)
def group_means(values, group, n_groups):
    """Per group (``group`` (m,) in 0 … n_groups − 1, −1: none) the mean (n_groups, k) of the rows of
    ``values`` (m, k), summed in row order."""
    k = values.shape[1]
    sums = np.zeros((n_groups, k))
    counts = np.zeros(n_groups)
    for i in range(len(group)):
        g = group[i]
        if g < 0:
            continue
        for a in range(k):
            sums[g, a] += values[i, a]
        counts[g] += 1.0
    for g in range(n_groups):
        for a in range(k):
            sums[g, a] /= counts[g]
    return sums


@numba.njit(cache=True, nogil=True)
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@numba.njit(cache=True, nogil=True)
def label_cells(cells):
    """Connected-component label (0-based) of each integer cell (n, k), k = 2 or 3, with every
    cell touching the 3^k − 1 around it (the full-connectivity ``structure`` of
    ``scipy.ndimage.label``); components numbered by their first cell in C order of the cells'
    bounding grid, as ``ndimage.label`` numbers them. Repeated cells share a label."""
    n, k = cells.shape
    lo = np.empty(k, np.int64)
    dims = np.empty(k, np.int64)
    for a in range(k):
        lo[a] = cells[:, a].min()
        dims[a] = cells[:, a].max() - lo[a] + 1
    # flat index of each cell on its bounding grid (C order), padded by one cell on every side
    pdims = dims + 2
    flat = np.zeros(n, np.int64)
    for i in range(n):
        f = 0
        for a in range(k):
            f = f * pdims[a] + (cells[i, a] - lo[a] + 1)
        flat[i] = f
    size = 1
    for a in range(k):
        size *= pdims[a]
    occupant = np.full(size, -1, np.int32)
    parent = np.arange(n)
    for i in range(n):
        if occupant[flat[i]] >= 0:
            parent[_find(parent, i)] = _find(parent, occupant[flat[i]])
        else:
            occupant[flat[i]] = i
    # neighbour offsets on the padded grid that come before the cell in C order (every touching
    # pair is joined once, from its later cell)
    m = 3**k // 2
    offsets = np.zeros(m, np.int64)
    for c in range(m):
        rest, off = c, 0
        for a in range(k):
            off = off * pdims[a] + (rest // 3 ** (k - 1 - a)) % 3 - 1
        offsets[c] = off
    for i in range(n):
        for c in range(m):
            j = occupant[flat[i] + offsets[c]]
            if j >= 0:
                ri, rj = _find(parent, i), _find(parent, j)
                if ri != rj:
                    parent[max(ri, rj)] = min(ri, rj)
    # number the components by their smallest flat index
    first = np.full(n, size, np.int64)
    for i in range(n):
        r = _find(parent, i)
        if flat[i] < first[r]:
            first[r] = flat[i]
    roots = np.empty(n, np.int64)
    nr = 0
    for i in range(n):
        if parent[i] == i:
            roots[nr] = i
            nr += 1
    roots = roots[:nr]
    order = np.argsort(first[roots])
    label_of_root = np.empty(n, np.int64)
    for rank in range(nr):
        label_of_root[roots[order[rank]]] = rank
    labels = np.empty(n, np.int64)
    for i in range(n):
        labels[i] = label_of_root[_find(parent, i)]
    return labels


@numba.njit(cache=True, nogil=True)
def _layer_scores(layer):
    """``np.convolve(np.bincount(layer − min), np.ones(3), mode="same")`` of the integer
    ``layer`` coordinates (the point count of each layer and its two neighbours), and the min."""
    base = layer.min()
    m = layer.max() - base + 1
    counts = np.zeros(m + 4)
    for v in layer:
        counts[v - base + 2] += 1.0
    # full convolution: full[j] = x[j−2] + x[j−1] + x[j]; "same" keeps max(m, 3) of it, centred
    size = max(m, 3)
    start = (m + 2 - size) // 2
    scores = np.empty(size)
    for i in range(size):
        j = start + i
        scores[i] = counts[j] + counts[j + 1] + counts[j + 2]
    return scores, base


@numba.njit(cache=True, nogil=True)
def group_voxels(points, cells, voxel, min_plane_points, min_plane_length, min_cluster_points, max_planes, plane_inlier):
    """The planes-then-clusters grouping of :func:`.obstacles.group_obstacles` on the voxel
    centroids ``points`` (n, 3, absolute frame) in their voxel ``cells`` (n, 3): the group of each
    voxel (n,; −1: none, too small a cluster) and the plane axis of each group (0 / 1 for a piece
    of a plane x = c / y = c, −1 for a Euclidean cluster), groups in the order they were found."""
    n = len(points)
    group = np.full(n, -1, np.int64)
    axes = np.empty(n, np.int64)
    n_groups = 0
    whole = label_cells(cells)
    whole_size = np.bincount(whole)
    free = np.ones(n, np.bool_)
    for _ in range(max_planes):
        best_score, best_axis, best_layer = -1.0, -1, 0
        for axis in range(2):
            layer = cells[free, axis]
            if len(layer) == 0:
                continue
            scores, base = _layer_scores(layer)
            k = np.argmax(scores)
            if best_axis < 0 or scores[k] > best_score:
                best_score, best_axis, best_layer = scores[k], axis, k + base
        if best_axis < 0 or best_score < min_plane_points:
            break
        axis = best_axis
        in_layer = free & (np.abs(cells[:, axis] - best_layer) <= 1)
        surface = np.median(points[in_layer, axis])
        idx = np.flatnonzero(free & (np.abs(points[:, axis] - surface) <= plane_inlier))
        if len(idx) < min_plane_points:
            break
        # split the plane into connected pieces along its two in-plane axes
        other = 1 - axis
        in_plane = np.empty((len(idx), 2), np.int64)
        for i in range(len(idx)):
            in_plane[i, 0] = cells[idx[i], other]
            in_plane[i, 1] = cells[idx[i], 2]
        pieces = label_cells(in_plane)
        accepted = False
        for p in range(pieces.max() + 1):
            members = idx[pieces == p]
            values = points[members, other]
            extent = values.max() - values.min() + voxel
            if len(members) >= min_plane_points and extent >= min_plane_length:
                group[members] = n_groups
                axes[n_groups] = axis
                n_groups += 1
                free[members] = False
                accepted = True
        if not accepted:
            break
    rest = np.flatnonzero(free)
    if len(rest):
        labels = label_cells(cells[rest])
        first = np.full(labels.max() + 1, -1, np.int64)
        for i in range(len(rest)):
            if first[labels[i]] < 0:
                first[labels[i]] = rest[i]
        group_of_label = np.full(len(first), -1, np.int64)
        for lab in range(len(first)):
            # the size filter applies to the connected piece of the whole obstacle set
            if whole_size[whole[first[lab]]] >= min_cluster_points:
                group_of_label[lab] = n_groups
                axes[n_groups] = -1
                n_groups += 1
        for i in range(len(rest)):
            if group_of_label[labels[i]] >= 0:
                group[rest[i]] = group_of_label[labels[i]]
    return group, axes[:n_groups]


@numba.njit(cache=True, nogil=True)
def grid_rays(depth, stride, fx, fy, cx, cy, max_depth, cell_valid, seen_fraction):
    """One point per ``stride`` × ``stride`` pixel cell of ``depth`` (H, W, m; cell (r, c) covers
    rows r·stride … and columns c·stride …): its depth z (h, w), validity (finite,
    0.05 < z < ``max_depth``), viewing ray (h, w, 3; z = 1; pinhole fx, fy, cx, cy in px) and
    pixel (rows, cols: (h, w) int). The point is the cell's centre pixel; when that is invalid but
    at least ``seen_fraction`` of the cell's pixels are valid (``cell_valid`` (h, w): the valid
    fraction of each cell), it is the valid pixel nearest the
    centre (the cell was seen: an invalid centre must not hide what the rest of the cell saw,
    e.g. the nose of a step just beyond a drop edge, or an obstacle in the bottom rows)."""
    height, width = depth.shape[0], depth.shape[1]
    h, w = (height + stride - 1) // stride, (width + stride - 1) // stride
    z = np.empty((h, w))
    valid = np.empty((h, w), np.bool_)
    rays = np.empty((h, w, 3))
    rows = np.empty((h, w), np.int64)
    cols = np.empty((h, w), np.int64)
    half = stride // 2
    for r in range(h):
        r0, r1 = r * stride, min((r + 1) * stride, height)
        for c in range(w):
            c0, c1 = c * stride, min((c + 1) * stride, width)
            pr, pc = min(r0 + half, r1 - 1), min(c0 + half, c1 - 1)
            d = np.float64(depth[pr, pc])
            ok = np.isfinite(d) and d > 0.05 and d < max_depth
            if not ok and cell_valid[r, c] >= seen_fraction:
                best, br, bc = -1, pr, pc
                for rr in range(r0, r1):
                    for cc in range(c0, c1):
                        e = np.float64(depth[rr, cc])
                        if np.isfinite(e) and e > 0.05 and e < max_depth:
                            dist = (rr - pr) * (rr - pr) + (cc - pc) * (cc - pc)
                            if best < 0 or dist < best:
                                best, br, bc = dist, rr, cc
                if best >= 0:
                    pr, pc, d, ok = br, bc, np.float64(depth[br, bc]), True
            z[r, c] = d
            valid[r, c] = ok
            rows[r, c], cols[r, c] = pr, pc
            rays[r, c, 0] = (np.float64(pc) - cx) / fx
            rays[r, c, 1] = (np.float64(pr) - cy) / fy
            rays[r, c, 2] = 1.0
    return z, valid, rays, rows, cols


@numba.njit(cache=True, nogil=True)
def valid_mask_u8(depth, lo, hi, rows, cols):
    """(rows, cols) uint8: 255 where ``depth`` (compared in its own dtype) lies strictly between
    ``lo`` and ``hi`` (NaN: 0), 0 elsewhere and outside ``depth``."""
    out = np.zeros((rows, cols), np.uint8)
    for r in range(min(rows, depth.shape[0])):
        for c in range(min(cols, depth.shape[1])):
            d = depth[r, c]
            if d > lo and d < hi:
                out[r, c] = 255
    return out


@numba.njit(cache=True, nogil=True)
def percentile75_exceeds(depth, u, v, window, threshold):
    """Whether the 75th percentile (linear, as ``np.percentile`` in ``depth``'s dtype) of the
    finite positive values of ``depth`` within ± ``window`` px of pixel (u, v) exceeds
    ``threshold``, needing at least 3 such values."""
    r0, r1 = max(v - window, 0), min(v + window + 1, depth.shape[0])
    c0, c1 = max(u - window, 0), min(u + window + 1, depth.shape[1])
    values = np.empty((r1 - r0) * (c1 - c0), depth.dtype)
    n = 0
    for r in range(r0, r1):
        for c in range(c0, c1):
            d = depth[r, c]
            if np.isfinite(d) and d > 0:
                values[n] = d
                n += 1
    if n < 3:
        return False
    values = np.sort(values[:n])
    index = 0.75 * (n - 1)
    below = int(np.floor(index))
    t = index - below
    a = values[below]
    b = values[min(below + 1, n - 1)]
    diff = b - a
    # NumPy's _lerp in the data's dtype: a + diff·t, or b − diff·(1 − t) from t = 0.5 on
    weights = np.empty(2, depth.dtype)
    weights[0], weights[1] = t, 1.0 - t
    value = b - diff * weights[1] if t >= 0.5 else a + diff * weights[0]
    return value > threshold


@numba.njit(cache=True, nogil=True)
def drop_edge_mask(grid, height, valid, cell_valid, down, d, tol, tol_z2, z_limit, range_margin, seen_fraction):
    """(h − 1, w) bool: which grid points of rows 1 … h − 1 are the floor's edge at a drop; the
    column scan of :func:`navaid_plugins.free_space._drop_edges` (which documents the rule) on the
    grid points ``grid`` (h, w, 3), their ``height`` above the floor (h, w, m), ``valid`` (h, w),
    the valid fraction of their pixel cells ``cell_valid`` (h, w), their rays' component along
    the floor normal ``down`` (h, w) and the floor offset ``d`` (m)."""
    rows, cols = valid.shape
    edge = np.zeros((max(rows - 1, 0), cols), np.bool_)
    reach = z_limit - range_margin
    ground = np.empty(rows, np.bool_)
    in_range = np.empty(rows, np.bool_)
    seen_in_range = np.empty(rows, np.bool_)
    nearest = np.empty(rows, np.int64)
    for c in range(cols):
        seen_any = False
        last = -1
        for r in range(rows):
            z = grid[r, c, 2]
            ground[r] = valid[r, c] and abs(height[r, c]) <= 2.0 * (tol + tol_z2 * z * z)
            # the nearest valid point at or above, isolated valid points (speckle) skipped
            solid = valid[r, c] and ((r > 0 and valid[r - 1, c]) or (r < rows - 1 and valid[r + 1, c]))
            if solid:
                last = r
            nearest[r] = last
            dr = down[r, c]
            # a cell with no valid pixel at all has no margin: the floor at the limit has dropouts
            # but always leaves some pixels in its cells
            limit = z_limit if cell_valid[r, c] == 0.0 else reach
            in_range[r] = dr < 0 and -d / (dr if dr < 0 else -1.0) < limit
            seen_any = seen_any or (in_range[r] and cell_valid[r, c] >= seen_fraction)
            seen_in_range[r] = seen_any
        for e in range(rows - 1):
            if not (ground[e + 1] and not ground[e]):
                continue
            above = nearest[e]
            a = max(above, 0)
            z_here = grid[e + 1, c, 2]
            jump = above >= 0 and not ground[a] and (
                grid[a, c, 2] > z_here + 0.25 + 0.02 * (z_here * z_here) or height[a, c] < 0
            )
            clear = True if e == 0 else not seen_in_range[e - 1]
            only_neighbour = True if e == 0 else not in_range[e - 1]
            clear = clear and (not only_neighbour or cell_valid[e, c] < 0.5)
            unseen_floor = not valid[e, c] and in_range[e] and clear
            edge[e, c] = jump or unseen_floor
    return edge


def load_kernels() -> None:
    """Compile every kernel (or load it from numba's on-disk cache) for the argument types the
    plugin passes."""
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    ray_distances(np.zeros(2), np.array([[1.0, 0.0]]), square, np.roll(square, -1, axis=0), 10.0)
    segment_crossings(square, np.roll(square, -1, axis=0))
    simplify_ring(square, 1e-4, 64)
    pts = np.zeros((2, 3))
    voxel_centroids(pts, 0.1)
    group_extents(np.zeros((2, 2)), np.zeros(2, np.int64), 1)
    group_means(np.zeros((2, 6)), np.zeros(2, np.int64), 1)
    for depth in (np.ones((4, 4), np.float32), np.ones((4, 4))):
        grid_rays(depth, 2, 1.0, 1.0, 1.0, 1.0, 8.0, np.ones((2, 2)), 0.2)
        valid_mask_u8(depth, depth.dtype.type(0.05), depth.dtype.type(8.0), 4, 4)
        percentile75_exceeds(depth, 1, 1, 6, 0.5)
    grid = np.ones((4, 4, 3))
    drop_edge_mask(grid, np.ones((4, 4)), np.ones((4, 4), np.bool_), np.ones((4, 4)), -np.ones((4, 4)), 1.0, 0.05, 0.003, 4.0, 0.1, 0.2)
    label_cells(np.zeros((2, 3), np.int64))
    group_voxels(pts, np.zeros((2, 3), np.int64), 0.1, 25, 0.6, 3, 8, 0.06)

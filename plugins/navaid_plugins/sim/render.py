"""Ray casting of a sim scene with Open3D's ``RaycastingScene`` and shading of the hits.

Visibility is always decided by Open3D (Embree): every pixel's surface is the face that
``RaycastingScene.cast_rays`` returns for it, or one that provably is. With ``stride`` 2 (coarse
to fine), Open3D casts every 16th pixel in both directions; then at strides 8, 4, 2 and 1 a
block of four samples that see the same face fills the samples inside it when no face edge of
the scene, projected into the image, passes within :data:`EDGE_MARGIN_PX` of the block, and
Open3D casts the others. This is exact: faces are planar and convex, so over a block that no
projected edge crosses each face covers all of it or none of it, and where one face is in front
of another is a half-plane of the block, which would contain a corner sample. (Where two boxes
have coplanar overlapping faces Open3D's choice between them is arbitrary, cast or filled.)
Depth, hit point, texture coordinates and labels then come in closed form from the pixel's face
plane (faces are planar), fused in one numba kernel.

Frames: camera OpenCV (x right, y down, z forward); world = absolute (z up). Depth is along the
optical axis (m); the rays' camera directions have z = 1 so the ray parameter is the depth.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np
import open3d as o3d
import open3d.core as o3c

from navaid import Intrinsics

from .bands import INLINE, RowBands
from .scene import Scene
from .stages import NO_CLOCK, StageClock
from .textures import TEXTURE_SIZE, atlas

__all__ = ["SceneGeometry", "Rendered", "render", "camera_rays", "LIGHT_DIRECTION"]

#: Direction towards the (distant) light in the world; with the ambient term it gives every face
#: orientation its own brightness, the same from every viewpoint (photometric consistency).
LIGHT_DIRECTION = np.array([0.35, 0.55, 0.76]) / np.linalg.norm([0.35, 0.55, 0.76])
AMBIENT = 0.5
#: coarse-to-fine casting: Open3D casts every 16th pixel in both directions, then at each finer
#: stride the samples that the coarser grid cannot fill, down to every pixel
COARSE_STRIDES = (16, 8, 4, 2, 1)
#: a block of four samples fills the samples inside it only when no face edge passes within this
#: many pixels of it (far more than the float32 rounding of the rays and of the mesh's vertices)
EDGE_MARGIN_PX = 0.1


class SceneGeometry:
    """Everything the renderer needs about one scene, built once and cached by scene content.

    Per face (6 per box): unit ``normal`` (F, 3) and ``offset`` (plane n·X + offset = 0, world),
    texture axes ``tu``/``tv`` (F, 3) and ``uv0`` (F, 2) m, ``material`` index, ``label`` id
    (uint8), ``shade`` factor, ``ir`` reflectivity; ``obj`` the item index. The Open3D scene holds
    two triangles per face, triangle k belonging to face k // 2. ``edges`` (E, 2, 3): every face
    edge once (world, m) and ``edge_faces`` (E, K) the faces it bounds (−1 padded), for the
    coarse-to-fine casting's edge test; ``face_box`` (F,) the box of each face (6 per box).
    """

    def __init__(self, scene: Scene, texture_seed: int):
        self.scene = scene
        ids = scene.item_label_ids()
        materials: list[str] = []
        rows = []
        for k, item in enumerate(scene.items):
            for box in item.boxes:
                if box.material not in materials:
                    materials.append(box.material)
                for n, tu, tv, corners in box.faces():
                    rows.append((n, tu, tv, corners, materials.index(box.material), ids[k][0], k, item.uv_offset))
        f = len(rows)
        self.normal = np.array([r[0] for r in rows], np.float64)
        corners = np.array([r[3] for r in rows], np.float64)
        self.offset = -np.einsum("fi,fi->f", self.normal, corners[:, 0])
        self.tu = np.array([r[1] for r in rows], np.float64)
        self.tv = np.array([r[2] for r in rows], np.float64)
        self.uv0 = np.array([r[7] for r in rows], np.float64)
        self.material = np.array([r[4] for r in rows], np.int32)
        self.label = np.array([r[5] for r in rows], np.uint8)
        self.obj = np.array([r[6] for r in rows], np.int32)
        self.materials = materials
        textures, self.texel_m, ir = atlas(materials, texture_seed)
        self.mip, self.mip_offset, self.mip_levels = _mip_pyramid(textures)
        #: 1 / (texel size of mip level l of material m) (texels per metre), (M, L)
        self.inv_texel = 1.0 / (self.texel_m[:, None] * (1 << np.arange(self.mip_levels))[None, :])
        self.ir = ir[self.material].astype(np.float32)
        self.edges, self.edge_faces = _unique_edges(corners)
        self.face_box = np.repeat(np.arange(f // 6, dtype=np.int32), 6)
        lam = np.abs(self.normal @ LIGHT_DIRECTION)
        self.shade = (AMBIENT + (1 - AMBIENT) * lam).astype(np.float32)
        vertices = corners.reshape(-1, 3).astype(np.float32)
        base = 4 * np.arange(f, dtype=np.uint32)[:, None]
        tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=1).reshape(-1, 3).astype(np.uint32)
        self.raycaster = o3d.t.geometry.RaycastingScene()
        self.raycaster.add_triangles(o3c.Tensor(vertices), o3c.Tensor(tris))

    def visible_faces(self, camera: np.ndarray) -> np.ndarray:
        """(F,) bool: the faces a camera at ``camera`` (3,) world may see: those facing it (or
        edge-on), and every face of a box it is inside. A face turned away from a camera outside
        its (closed, convex) box is always behind the box's front faces."""
        front = self.normal @ camera + self.offset > -1e-9
        inside = ~front.reshape(-1, 6).any(axis=1)
        return front | inside[self.face_box]

    def cast(self, rays: np.ndarray) -> np.ndarray:
        """Face index hit by each ray (−1 for none); ``rays`` (N, 6) float32 world origin and
        direction, as Open3D takes them."""
        hit = self.raycaster.cast_rays(o3c.Tensor.from_numpy(rays))
        # primitive ids are uint32 with INVALID_ID = 2^32 − 1: as int32 that is −1, and the
        # arithmetic shift keeps it −1 while it halves the valid ids (triangle k → face k // 2)
        return hit["primitive_ids"].numpy().view(np.int32) >> 1


def _unique_edges(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The edges of the faces ``corners`` (F, 4, 3), each once (faces share their edges; ends
    equal to 1e-9 m are the same point): ``(edges (E, 2, 3), owners (E, K) int32)``, the faces
    each edge bounds (−1 padded)."""
    seen: dict[tuple, tuple[np.ndarray, list[int]]] = {}
    for f, quad in enumerate(corners):
        for a, b in zip(quad, np.roll(quad, -1, axis=0)):
            key = tuple(sorted((tuple(np.round(a, 9) + 0.0), tuple(np.round(b, 9) + 0.0))))
            seen.setdefault(key, (np.stack([a, b]), []))[1].append(f)
    edges = np.ascontiguousarray(np.array([e for e, _ in seen.values()], np.float64).reshape(-1, 2, 3))
    owners = np.full((len(seen), max((len(o) for _, o in seen.values()), default=1)), -1, np.int32)
    for k, (_, faces) in enumerate(seen.values()):
        owners[k, : len(faces)] = faces
    return edges, owners


def _mip_pyramid(textures: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Mipmaps of the (M, S, S, 3) textures packed as 0x00BBGGRR uint32 in one flat array:
    ``(texels, offset (M, L) of level l of material m, L)``; level l is S/2^l wide (box filter)."""
    m, size = textures.shape[:2]
    levels = int(np.log2(size)) - 2
    chunks, offsets, pos = [], np.zeros((m, levels), np.int64), 0
    for k in range(m):
        img = textures[k].astype(np.float32)
        for level in range(levels):
            if level:
                img = 0.25 * (img[0::2, 0::2] + img[1::2, 0::2] + img[0::2, 1::2] + img[1::2, 1::2])
            q = np.clip(img + 0.5, 0, 255).astype(np.uint32)
            chunks.append((q[..., 0] | (q[..., 1] << 8) | (q[..., 2] << 16)).reshape(-1))
            offsets[k, level] = pos
            pos += chunks[-1].size
    return np.concatenate(chunks), offsets, levels


@lru_cache(maxsize=16)
def camera_rays(intr: Intrinsics) -> np.ndarray:
    """(H, W, 3) float64 camera-frame ray directions of the pixel centres, z = 1."""
    u, v = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    d = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(u.shape)], axis=-1)
    d.setflags(write=False)
    return d


@dataclass
class Rendered:
    """Noise-free render of one view: ``face`` (H, W) int32 (−1 none), ``depth`` (H, W) float32
    m along the optical axis (0 = nothing), ``color`` (H, W, 3) uint8 with sensor noise of
    ``color_sigma``, ``labels`` (H, W) uint8 object ids, ``cos_incidence`` (H, W) float32,
    ``ir`` (H, W) float32 effective IR reflectivity (0 on glass and where nothing was hit),
    ``recast_fraction`` the number of rays Open3D cast over the number of pixels."""

    face: np.ndarray
    depth: np.ndarray
    color: np.ndarray
    labels: np.ndarray
    cos_incidence: np.ndarray
    ir: np.ndarray
    recast_fraction: float


@numba.njit(cache=True)
def _world_rays(dirs, rot, origin):
    """(N, 6) float32 Open3D rays (origin, world direction) of the camera-frame directions
    ``dirs`` (N, 2): (x, y) of rays with z = 1."""
    out = np.empty((dirs.shape[0], 6), np.float32)
    for k in range(dirs.shape[0]):
        x, y = dirs[k, 0], dirs[k, 1]
        out[k, 0], out[k, 1], out[k, 2] = origin[0], origin[1], origin[2]
        for r in range(3):
            out[k, 3 + r] = rot[r, 0] * x + rot[r, 1] * y + rot[r, 2]
    return out


@lru_cache(maxsize=16)
def _ray_table(intr: Intrinsics, stride: int) -> np.ndarray:
    """(N, 2) float64 (x, y) camera-frame directions (z = 1) of the pixels with both coordinates
    multiples of ``stride``, row by row (stride 1: every pixel, flat index v·W + u)."""
    d = camera_rays(intr)[::stride, ::stride, :2]
    table = np.ascontiguousarray(d.reshape(-1, 2))
    table.setflags(write=False)
    return table


@numba.njit(cache=True)
def _edge_blocks(edges, edge_faces, visible, rot, origin, fx, fy, cx, cy, block, n_rows, n_cols, margin):
    """(n_rows, n_cols) bool: the image blocks (block (J, I) spans the pixels [J·block,
    (J+1)·block] × [I·block, (I+1)·block]) that some of the ``edges`` (E, 2, 3) world bounding
    a ``visible`` face (``edge_faces`` (E, K)), seen by the camera at (``rot``, ``origin``) =
    T_world_camera and clipped at 1 mm in front of it, passes within ``margin`` px of."""
    mask = np.zeros((n_rows, n_cols), np.bool_)
    z_near = 1e-3
    for e in range(edges.shape[0]):
        bounds_visible = False
        for k in range(edge_faces.shape[1]):
            if edge_faces[e, k] >= 0 and visible[edge_faces[e, k]]:
                bounds_visible = True
        if not bounds_visible:
            continue
        pa = np.empty(3)
        pb = np.empty(3)
        for r in range(3):  # camera frame: Rᵀ (X − t)
            pa[r] = rot[0, r] * (edges[e, 0, 0] - origin[0]) + rot[1, r] * (edges[e, 0, 1] - origin[1]) + rot[2, r] * (edges[e, 0, 2] - origin[2])
            pb[r] = rot[0, r] * (edges[e, 1, 0] - origin[0]) + rot[1, r] * (edges[e, 1, 1] - origin[1]) + rot[2, r] * (edges[e, 1, 2] - origin[2])
        if pa[2] < z_near and pb[2] < z_near:
            continue
        if pa[2] < z_near:
            pa = pb + (pa - pb) * ((pb[2] - z_near) / (pb[2] - pa[2]))
        elif pb[2] < z_near:
            pb = pa + (pb - pa) * ((pa[2] - z_near) / (pa[2] - pb[2]))
        ua, va = fx * pa[0] / pa[2] + cx, fy * pa[1] / pa[2] + cy
        ub, vb = fx * pb[0] / pb[2] + cx, fy * pb[1] / pb[2] + cy
        j0 = max(0, int(np.floor((min(va, vb) - margin) / block)))
        j1 = min(n_rows - 1, int(np.floor((max(va, vb) + margin) / block)))
        for j in range(j0, j1 + 1):
            # the part of the segment within the block row's slab of v (widened by the margin)
            t0, t1 = 0.0, 1.0
            if vb != va:
                ta = (j * block - margin - va) / (vb - va)
                tb = ((j + 1) * block + margin - va) / (vb - va)
                t0, t1 = max(0.0, min(ta, tb)), min(1.0, max(ta, tb))
                if t0 > t1:
                    continue
            u0, u1 = ua + t0 * (ub - ua), ua + t1 * (ub - ua)
            i0 = max(0, int(np.floor((min(u0, u1) - margin) / block)))
            i1 = min(n_cols - 1, int(np.floor((max(u0, u1) + margin) / block)))
            for i in range(i0, i1 + 1):
                mask[j, i] = True
    return mask


@numba.njit(cache=True)
def _refine_grid(coarse, crossed, height, width, stride, image_width):
    """The faces (``height``, ``width``) int32 of the sample grid of ``stride`` px from the grid
    of twice its stride, ``coarse`` (its every second sample in both directions): those samples
    and the samples inside every block of four coarse samples that see the same face and that
    no edge crosses (``crossed``); −3 for the others, which are to be cast: returned as their
    flat indices in the grid and as flat pixel indices (v·``image_width`` + u)."""
    out = np.full((height, width), -3, np.int32)
    hc, wc = coarse.shape
    for j in range(hc):
        for i in range(wc):
            out[2 * j, 2 * i] = coarse[j, i]
    for j in range(hc - 1):
        for i in range(wc - 1):
            f = coarse[j, i]
            if crossed[j, i] or coarse[j, i + 1] != f or coarse[j + 1, i] != f or coarse[j + 1, i + 1] != f:
                continue
            out[2 * j, 2 * i + 1] = f
            out[2 * j + 1, 2 * i] = f
            out[2 * j + 1, 2 * i + 1] = f
            out[2 * j + 1, 2 * i + 2] = f
            out[2 * j + 2, 2 * i + 1] = f
    todo = np.empty(height * width, np.int64)
    pixels = np.empty(height * width, np.int64)
    n = 0
    for j in range(height):
        for i in range(width):
            if out[j, i] == -3:
                todo[n] = j * width + i
                pixels[n] = stride * j * image_width + stride * i
                n += 1
    return out, todo[:n], pixels[:n]


@numba.njit(cache=True)
def _pixel_rays(dirs, pixels, rot, origin):
    """:func:`_world_rays` of the rows ``pixels`` of ``dirs``."""
    out = np.empty((pixels.size, 6), np.float32)
    for k in range(pixels.size):
        x, y = dirs[pixels[k], 0], dirs[pixels[k], 1]
        out[k, 0], out[k, 1], out[k, 2] = origin[0], origin[1], origin[2]
        for r in range(3):
            out[k, 3 + r] = rot[r, 0] * x + rot[r, 1] * y + rot[r, 2]
    return out


@numba.njit(cache=True, fastmath=True, nogil=True)
def _shade(
    face, fx, fy, cx, cy, rot, origin, normal, offset, tu, tv, uv0, material, label, shade, ir,
    mip, mip_offset, mip_levels, tex_size, texel_m, inv_texel, bank, bank_offset, color_sigma,
    depth, color, labels, cosi, ir_out, v0, v1,
):
    """Rows [v0, v1) of the per-pixel depth, colour (mipmapped bilinear texture × face shade +
    noise), label, incidence cosine and effective IR reflectivity, written into the outputs.

    Two passes per row: the ray–plane hits, mip levels and texel addresses, then the texel
    fetches and blends (the fetches no longer wait on the hit arithmetic: about 10 % faster)."""
    height, width = face.shape
    bank_mask = bank.size - 1
    inv_fx = 1.0 / fx
    inv_fy = 1.0 / fy
    # per pixel of the row: flat addresses of the 2×2 texels, bilinear fractions, face shade and IR
    t00 = np.empty(width, np.int64)
    t01 = np.empty(width, np.int64)
    t10 = np.empty(width, np.int64)
    t11 = np.empty(width, np.int64)
    frac_s = np.empty(width)
    frac_q = np.empty(width)
    face_shade = np.empty(width, np.float32)
    face_ir = np.empty(width, np.float32)
    hit = np.empty(width, np.bool_)
    for v in range(v0, v1):
        ry = (v - cy) * inv_fy
        for u in range(width):
            f = face[v, u]
            rx = (u - cx) * inv_fx
            dx = rot[0, 0] * rx + rot[0, 1] * ry + rot[0, 2]
            dy = rot[1, 0] * rx + rot[1, 1] * ry + rot[1, 2]
            dz = rot[2, 0] * rx + rot[2, 1] * ry + rot[2, 2]
            den = 0.0
            t = 0.0
            if f >= 0:
                den = normal[f, 0] * dx + normal[f, 1] * dy + normal[f, 2] * dz
                if abs(den) >= 1e-12:
                    t = -(normal[f, 0] * origin[0] + normal[f, 1] * origin[1] + normal[f, 2] * origin[2] + offset[f]) / den
            hit[u] = t > 0.0
            if not hit[u]:  # nothing hit (or a degenerate hit): zeros everywhere
                depth[v, u] = 0.0
                labels[v, u] = 0
                cosi[v, u] = 0.0
                ir_out[v, u] = 0.0
                color[v, u, 0] = 0
                color[v, u, 1] = 0
                color[v, u, 2] = 0
                continue
            px = origin[0] + t * dx
            py = origin[1] + t * dy
            pz = origin[2] + t * dz
            norm_d = np.sqrt(dx * dx + dy * dy + dz * dz)
            cos_i = abs(den) / norm_d
            m = material[f]
            # texel footprint of the pixel → mip level (geometric mean of the two axes)
            foot = t * norm_d * inv_fx / (np.sqrt(max(cos_i, 0.05)) * texel_m[m])
            level = 0
            while foot >= 2.0 and level < mip_levels - 1:
                foot *= 0.5
                level += 1
            scale = inv_texel[m, level]
            size = tex_size >> level
            mask = size - 1
            base = mip_offset[m, level]
            s = (px * tu[f, 0] + py * tu[f, 1] + pz * tu[f, 2] + uv0[f, 0]) * scale - 0.5
            q = (px * tv[f, 0] + py * tv[f, 1] + pz * tv[f, 2] + uv0[f, 1]) * scale - 0.5
            s0 = np.floor(s)
            q0 = np.floor(q)
            frac_s[u] = s - s0
            frac_q[u] = q - q0
            x0 = int(s0) & mask
            y0 = int(q0) & mask
            x1 = (x0 + 1) & mask
            y1 = (y0 + 1) & mask
            t00[u] = base + y0 * size + x0
            t01[u] = base + y0 * size + x1
            t10[u] = base + y1 * size + x0
            t11[u] = base + y1 * size + x1
            face_shade[u] = shade[f]
            face_ir[u] = ir[f]
            depth[v, u] = t
            labels[v, u] = label[f]
            cosi[v, u] = cos_i
        for u in range(width):
            if not hit[u]:
                continue
            a = frac_s[u]
            c = frac_q[u]
            p00 = mip[t00[u]]
            p01 = mip[t01[u]]
            p10 = mip[t10[u]]
            p11 = mip[t11[u]]
            w00 = (1 - a) * (1 - c)
            w01 = a * (1 - c)
            w10 = (1 - a) * c
            w11 = a * c
            r = w00 * (p00 & 255) + w01 * (p01 & 255) + w10 * (p10 & 255) + w11 * (p11 & 255)
            g = w00 * ((p00 >> 8) & 255) + w01 * ((p01 >> 8) & 255) + w10 * ((p10 >> 8) & 255) + w11 * ((p11 >> 8) & 255)
            b = w00 * ((p00 >> 16) & 255) + w01 * ((p01 >> 16) & 255) + w10 * ((p10 >> 16) & 255) + w11 * ((p11 >> 16) & 255)
            k = 3 * (v * width + u) + bank_offset
            sh = face_shade[u]
            color[v, u, 0] = np.uint8(min(max(r * sh + color_sigma * bank[k & bank_mask] + 0.5, 0.0), 255.0))
            color[v, u, 1] = np.uint8(min(max(g * sh + color_sigma * bank[(k + 1) & bank_mask] + 0.5, 0.0), 255.0))
            color[v, u, 2] = np.uint8(min(max(b * sh + color_sigma * bank[(k + 2) & bank_mask] + 0.5, 0.0), 255.0))
            ir_out[v, u] = face_ir[u] * (0.4 + 0.6 * (0.299 * r + 0.587 * g + 0.114 * b) / 255.0)


def render(
    geom: SceneGeometry,
    world_from_camera: np.ndarray,
    intr: Intrinsics,
    stride: int = 2,
    bank: np.ndarray | None = None,
    bank_offset: int = 0,
    color_sigma: float = 0.0,
    bands: RowBands = INLINE,
    clock: StageClock = NO_CLOCK,
) -> Rendered:
    """Render the view of the camera at ``world_from_camera`` (T_world_camera 4×4).

    ``bank`` is a power-of-two-long array of standard normal numbers; ``color_sigma`` (grey
    levels) scales the colour noise drawn from it at ``bank_offset``. ``bands`` runs the shading
    in row bands on several threads; ``clock`` times the stages ("rays": the world rays,
    "ray casting": Open3D and the coarse-to-fine filling, "shading"). ``stride`` 1 casts every
    pixel, 2 casts coarse to fine (see the module docstring).
    """
    rot = np.ascontiguousarray(world_from_camera[:3, :3], np.float64)
    origin = np.ascontiguousarray(world_from_camera[:3, 3], np.float64)
    h, w = intr.height, intr.width
    if stride not in (1, 2):
        raise ValueError(f"stride must be 1 or 2, not {stride}")
    top = 1 if stride == 1 else COARSE_STRIDES[0]
    rays = _world_rays(_ray_table(intr, top), rot, origin)
    clock.lap("rays")
    face = geom.cast(rays).reshape(-(-h // top), -(-w // top))
    n_rays = len(rays)
    visible = geom.visible_faces(origin) if stride == 2 else None
    for fine in COARSE_STRIDES[1:] if stride == 2 else ():
        crossed = _edge_blocks(geom.edges, geom.edge_faces, visible, rot, origin, float(intr.fx), float(intr.fy),
                               float(intr.cx), float(intr.cy), 2.0 * fine, face.shape[0] - 1, face.shape[1] - 1, EDGE_MARGIN_PX)
        face, todo, pixels = _refine_grid(face, crossed, -(-h // fine), -(-w // fine), fine, w)
        clock.lap("ray casting")
        if todo.size:
            rays = _pixel_rays(_ray_table(intr, 1), pixels, rot, origin)
            clock.lap("rays")
            face.reshape(-1)[todo] = geom.cast(rays)
            n_rays += len(rays)
    clock.lap("ray casting")
    if bank is None:
        bank = np.zeros(1, np.float32)
        color_sigma = 0.0
    depth = np.empty((h, w), np.float32)
    color = np.empty((h, w, 3), np.uint8)
    labels = np.empty((h, w), np.uint8)
    cosi = np.empty((h, w), np.float32)
    ir = np.empty((h, w), np.float32)
    args = (
        face, float(intr.fx), float(intr.fy), float(intr.cx), float(intr.cy), rot, origin, geom.normal, geom.offset,
        geom.tu, geom.tv, geom.uv0, geom.material, geom.label, geom.shade, geom.ir, geom.mip, geom.mip_offset,
        geom.mip_levels, TEXTURE_SIZE, geom.texel_m, geom.inv_texel, bank, int(bank_offset), float(color_sigma),
        depth, color, labels, cosi, ir,
    )
    bands.run(lambda v0, v1: _shade(*args, v0, v1), h)
    clock.lap("shading")
    return Rendered(face, depth, color, labels, cosi, ir, n_rays / face.size)

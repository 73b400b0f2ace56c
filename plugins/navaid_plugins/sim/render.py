"""Ray casting of a sim scene with Open3D's ``RaycastingScene`` and shading of the hits.

Visibility is always decided by Open3D (Embree): every pixel's surface is the face that
``RaycastingScene.cast_rays`` returns for it. With ``stride`` 2, Open3D casts the rays of every
second pixel in both directions; a pixel between four samples that all hit the same face takes
that face (faces are planar and convex, so only a feature thinner than the 2-pixel sample step
can hide between them), every other pixel (near an edge) is cast again by Open3D at full
resolution. Depth, hit point, texture coordinates and labels then come in closed form from the
pixel's face plane (faces are planar), fused in one numba kernel.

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
from .textures import TEXTURE_SIZE, atlas

__all__ = ["SceneGeometry", "Rendered", "render", "camera_rays", "LIGHT_DIRECTION"]

#: Direction towards the (distant) light in the world; with the ambient term it gives every face
#: orientation its own brightness, the same from every viewpoint (photometric consistency).
LIGHT_DIRECTION = np.array([0.35, 0.55, 0.76]) / np.linalg.norm([0.35, 0.55, 0.76])
AMBIENT = 0.5


class SceneGeometry:
    """Everything the renderer needs about one scene, built once and cached by scene content.

    Per face (6 per box): unit ``normal`` (F, 3) and ``offset`` (plane n·X + offset = 0, world),
    texture axes ``tu``/``tv`` (F, 3) and ``uv0`` (F, 2) m, ``material`` index, ``label`` id
    (uint8), ``shade`` factor, ``ir`` reflectivity; ``obj`` the item index. The Open3D scene holds
    two triangles per face, triangle k belonging to face k // 2.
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
        self.ir = ir[self.material].astype(np.float32)
        lam = np.abs(self.normal @ LIGHT_DIRECTION)
        self.shade = (AMBIENT + (1 - AMBIENT) * lam).astype(np.float32)
        vertices = corners.reshape(-1, 3).astype(np.float32)
        base = 4 * np.arange(f, dtype=np.uint32)[:, None]
        tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=1).reshape(-1, 3).astype(np.uint32)
        self.raycaster = o3d.t.geometry.RaycastingScene()
        self.raycaster.add_triangles(o3c.Tensor(vertices), o3c.Tensor(tris))

    def cast(self, rays: np.ndarray) -> np.ndarray:
        """Face index hit by each ray (−1 for none); ``rays`` (N, 6) float32 world origin and
        direction, as Open3D takes them."""
        hit = self.raycaster.cast_rays(o3c.Tensor.from_numpy(rays))
        prim = hit["primitive_ids"].numpy().astype(np.int64)
        faces = np.where(prim == o3d.t.geometry.RaycastingScene.INVALID_ID, -1, prim // 2)
        return faces.astype(np.int32)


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
    ``recast_fraction`` the fraction of pixels Open3D cast again at full resolution."""

    face: np.ndarray
    depth: np.ndarray
    color: np.ndarray
    labels: np.ndarray
    cos_incidence: np.ndarray
    ir: np.ndarray
    recast_fraction: float


@numba.njit(cache=True)
def _world_rays(rays, rot, origin, pixels):
    """(N, 6) float32 Open3D rays (origin, world direction) of the flat pixel indices
    ``pixels`` of the camera rays ``rays`` (H, W, 3)."""
    width = rays.shape[1]
    out = np.empty((pixels.size, 6), np.float32)
    for k in range(pixels.size):
        v, u = divmod(pixels[k], width)
        x, y = rays[v, u, 0], rays[v, u, 1]
        out[k, 0], out[k, 1], out[k, 2] = origin[0], origin[1], origin[2]
        for r in range(3):
            out[k, 3 + r] = rot[r, 0] * x + rot[r, 1] * y + rot[r, 2]
    return out


@lru_cache(maxsize=16)
def _sample_pixels(height: int, width: int, stride: int) -> np.ndarray:
    """Flat indices of the pixels with both coordinates multiples of ``stride``."""
    v, u = np.mgrid[0:height:stride, 0:width:stride]
    return (v * width + u).reshape(-1).astype(np.int64)


@numba.njit(cache=True)
def _upsample_faces(low: np.ndarray, height: int, width: int) -> np.ndarray:
    """Full-resolution faces from the stride-2 samples (even pixels); −2 where the enclosing
    samples disagree (to be cast again)."""
    h2, w2 = low.shape
    out = np.empty((height, width), np.int32)
    for v in range(height):
        j0 = v // 2
        j1 = min(j0 + (v & 1), h2 - 1)
        for u in range(width):
            i0 = u // 2
            i1 = min(i0 + (u & 1), w2 - 1)
            f = low[j0, i0]
            if low[j0, i1] == f and low[j1, i0] == f and low[j1, i1] == f:
                out[v, u] = f
            else:
                out[v, u] = -2
    return out


@numba.njit(cache=True, fastmath=True, nogil=True)
def _shade(
    face, fx, fy, cx, cy, rot, origin, normal, offset, tu, tv, uv0, material, label, shade, ir,
    mip, mip_offset, mip_levels, tex_size, texel_m, bank, bank_offset, color_sigma,
    depth, color, labels, cosi, ir_out, v0, v1,
):
    """Rows [v0, v1) of the per-pixel depth, colour (mipmapped bilinear texture × face shade +
    noise), label, incidence cosine and effective IR reflectivity, written into the outputs."""
    height, width = face.shape
    bank_mask = bank.size - 1
    inv_fx = 1.0 / fx
    inv_fy = 1.0 / fy
    for v in range(v0, v1):
        ry = (v - cy) * inv_fy
        for u in range(width):
            f = face[v, u]
            depth[v, u] = 0.0
            labels[v, u] = 0
            cosi[v, u] = 0.0
            ir_out[v, u] = 0.0
            color[v, u, 0] = 0
            color[v, u, 1] = 0
            color[v, u, 2] = 0
            if f < 0:
                continue
            rx = (u - cx) * inv_fx
            dx = rot[0, 0] * rx + rot[0, 1] * ry + rot[0, 2]
            dy = rot[1, 0] * rx + rot[1, 1] * ry + rot[1, 2]
            dz = rot[2, 0] * rx + rot[2, 1] * ry + rot[2, 2]
            nx, ny, nz = normal[f, 0], normal[f, 1], normal[f, 2]
            den = nx * dx + ny * dy + nz * dz
            if abs(den) < 1e-12:
                continue
            t = -(nx * origin[0] + ny * origin[1] + nz * origin[2] + offset[f]) / den
            if t <= 0.0:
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
            scale = 1.0 / (texel_m[m] * (1 << level))
            size = tex_size >> level
            mask = size - 1
            base = mip_offset[m, level]
            s = (px * tu[f, 0] + py * tu[f, 1] + pz * tu[f, 2] + uv0[f, 0]) * scale - 0.5
            q = (px * tv[f, 0] + py * tv[f, 1] + pz * tv[f, 2] + uv0[f, 1]) * scale - 0.5
            s0 = np.floor(s)
            q0 = np.floor(q)
            a = s - s0
            c = q - q0
            x0 = int(s0) & mask
            y0 = int(q0) & mask
            x1 = (x0 + 1) & mask
            y1 = (y0 + 1) & mask
            p00 = mip[base + y0 * size + x0]
            p01 = mip[base + y0 * size + x1]
            p10 = mip[base + y1 * size + x0]
            p11 = mip[base + y1 * size + x1]
            w00 = (1 - a) * (1 - c)
            w01 = a * (1 - c)
            w10 = (1 - a) * c
            w11 = a * c
            r = w00 * (p00 & 255) + w01 * (p01 & 255) + w10 * (p10 & 255) + w11 * (p11 & 255)
            g = w00 * ((p00 >> 8) & 255) + w01 * ((p01 >> 8) & 255) + w10 * ((p10 >> 8) & 255) + w11 * ((p11 >> 8) & 255)
            b = w00 * ((p00 >> 16) & 255) + w01 * ((p01 >> 16) & 255) + w10 * ((p10 >> 16) & 255) + w11 * ((p11 >> 16) & 255)
            k = 3 * (v * width + u) + bank_offset
            sh = shade[f]
            color[v, u, 0] = np.uint8(min(max(r * sh + color_sigma * bank[k & bank_mask] + 0.5, 0.0), 255.0))
            color[v, u, 1] = np.uint8(min(max(g * sh + color_sigma * bank[(k + 1) & bank_mask] + 0.5, 0.0), 255.0))
            color[v, u, 2] = np.uint8(min(max(b * sh + color_sigma * bank[(k + 2) & bank_mask] + 0.5, 0.0), 255.0))
            depth[v, u] = t
            labels[v, u] = label[f]
            cosi[v, u] = cos_i
            ir_out[v, u] = ir[f] * (0.4 + 0.6 * (0.299 * r + 0.587 * g + 0.114 * b) / 255.0)


def render(
    geom: SceneGeometry,
    world_from_camera: np.ndarray,
    intr: Intrinsics,
    stride: int = 2,
    bank: np.ndarray | None = None,
    bank_offset: int = 0,
    color_sigma: float = 0.0,
    bands: RowBands = INLINE,
) -> Rendered:
    """Render the view of the camera at ``world_from_camera`` (T_world_camera 4×4).

    ``bank`` is a power-of-two-long array of standard normal numbers; ``color_sigma`` (grey
    levels) scales the colour noise drawn from it at ``bank_offset``. ``bands`` runs the shading
    in row bands on several threads.
    """
    rays = camera_rays(intr)
    rot = np.ascontiguousarray(world_from_camera[:3, :3], np.float64)
    origin = np.ascontiguousarray(world_from_camera[:3, 3], np.float64)
    h, w = intr.height, intr.width
    if stride == 1:
        face = geom.cast(_world_rays(rays, rot, origin, _sample_pixels(h, w, 1))).reshape(h, w)
        recast = 0.0
    elif stride == 2:
        low = geom.cast(_world_rays(rays, rot, origin, _sample_pixels(h, w, 2)))
        face = _upsample_faces(low.reshape((h + 1) // 2, (w + 1) // 2), h, w)
        todo = np.flatnonzero(face.reshape(-1) == -2)
        if todo.size:
            face.reshape(-1)[todo] = geom.cast(_world_rays(rays, rot, origin, todo))
        recast = todo.size / face.size
    else:
        raise ValueError(f"stride must be 1 or 2, not {stride}")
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
        geom.mip_levels, TEXTURE_SIZE, geom.texel_m, bank, int(bank_offset), float(color_sigma),
        depth, color, labels, cosi, ir,
    )
    bands.run(lambda v0, v1: _shade(*args, v0, v1), h)
    return Rendered(face, depth, color, labels, cosi, ir, recast)

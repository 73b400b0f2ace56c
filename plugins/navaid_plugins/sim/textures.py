"""Procedural surface textures and material properties of the sim scenes.

Each material is a tileable S×S RGB texture (S = 1024 texels, ``texel_m`` metres per texel, so a
texture repeats every ~5–10 m) generated deterministically from (material name, seed), plus its
infrared reflectivity (the Kinect's and the SR4000's active light; 0 = absorbs everything) and
whether it is glass (the IR pattern passes through: no depth).

Texture kinds: ``noise`` (plaster, multi-octave value noise), ``brick``, ``poster`` (plaster with
random posters: stripes, blobs, checkers, gradients), ``tiles``, ``wood``, ``carpet``, ``plain``
(nearly uniform: the feature-sparse walls), ``dark`` (monitor screens, black panels) and
``glass``. Textures are strong enough in gradients and corners for photometric odometry and SIFT.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["Material", "MATERIALS", "TEXTURE_SIZE", "texture", "atlas"]

TEXTURE_SIZE = 1024


@dataclass(frozen=True)
class Material:
    """``kind`` of procedural texture, ``color`` base RGB (0–255), ``texel_m`` metres per
    texel, ``ir`` infrared reflectivity in [0, 1], ``glass`` True when IR passes through."""

    kind: str
    color: tuple[int, int, int]
    texel_m: float = 0.008
    ir: float = 0.6
    glass: bool = False


MATERIALS: dict[str, Material] = {
    "plaster": Material("noise", (205, 200, 188), 0.006, 0.7),
    "plaster-blue": Material("noise", (150, 175, 205), 0.006, 0.6),
    "brick": Material("brick", (160, 78, 58), 0.004, 0.5),
    "poster": Material("poster", (215, 210, 196), 0.006, 0.7),
    "poster-green": Material("poster", (170, 200, 160), 0.006, 0.6),
    "plain": Material("plain", (200, 198, 192), 0.006, 0.7),
    "plain-blue": Material("plain", (160, 180, 205), 0.006, 0.6),
    "tiles": Material("tiles", (180, 176, 168), 0.006, 0.6),
    "carpet": Material("carpet", (95, 100, 120), 0.004, 0.4),
    "concrete": Material("noise", (150, 150, 148), 0.005, 0.5),
    "wood": Material("wood", (160, 115, 70), 0.003, 0.5),
    "wood-light": Material("wood", (200, 170, 120), 0.003, 0.6),
    "cardboard": Material("noise", (180, 140, 90), 0.002, 0.6),
    "fabric": Material("carpet", (60, 80, 140), 0.002, 0.35),
    "fabric-red": Material("carpet", (150, 50, 45), 0.002, 0.35),
    "metal": Material("noise", (140, 142, 150), 0.003, 0.45),
    "dark": Material("dark", (18, 18, 22), 0.004, 0.04),
    "glass": Material("glass", (150, 185, 200), 0.01, 0.0, glass=True),
    "ceiling": Material("plain", (232, 232, 228), 0.01, 0.8),
}


def _value_noise(rng: np.random.Generator, size: int, octaves: tuple[int, ...]) -> np.ndarray:
    """Tileable fractal noise in [−1, 1], (size, size) float32.

    White noise filtered in the Fourier domain (so it wraps around seamlessly) to the spatial
    frequencies of ``octaves`` (cycles per texture side), each octave weighted so that it carries about the same energy.
    """
    white = rng.standard_normal((size, size)).astype(np.float32)
    spec = np.fft.rfft2(white)
    fy = np.fft.fftfreq(size)[:, None] * size
    fx = np.fft.rfftfreq(size)[None, :] * size
    f = np.hypot(fx, fy)
    gain = np.zeros_like(f)
    for cycles in octaves:
        gain += np.exp(-0.5 * (np.log2(np.maximum(f, 1e-3) / cycles) / 0.7) ** 2) / cycles
    out = np.fft.irfft2(spec * gain, s=(size, size)).astype(np.float32)
    out /= 2.5 * out.std() + 1e-9
    return np.clip(out, -1, 1)


def _shade(base: tuple[int, int, int], intensity: np.ndarray, amount: float) -> np.ndarray:
    """RGB float image base·(1 + amount·intensity)."""
    col = np.asarray(base, np.float32)
    return col[None, None, :] * (1.0 + amount * intensity[..., None])


def _noise_texture(rng, m: Material, s: int) -> np.ndarray:
    n = _value_noise(rng, s, (4, 16, 64, 256))
    return _shade(m.color, n, 0.35)


def _plain_texture(rng, m: Material, s: int) -> np.ndarray:
    n = _value_noise(rng, s, (2, 4))
    return _shade(m.color, n, 0.04)


def _brick_texture(rng, m: Material, s: int) -> np.ndarray:
    img = np.zeros((s, s, 3), np.float32)
    bh, bw = 16, 48  # texels: 6.4 × 19.2 cm bricks at 4 mm/texel (plus mortar)
    base = np.asarray(m.color, np.float32)
    for row in range(s // bh):
        shift = (row % 2) * bw // 2
        for col in range(-1, s // bw + 1):
            tint = base * rng.uniform(0.7, 1.2) + rng.uniform(-12, 12, 3)
            x0 = col * bw + shift
            xs = np.arange(x0 + 2, x0 + bw - 1) % s
            img[row * bh + 2 : row * bh + bh - 1, xs] = tint
    mortar = np.all(img == 0, axis=2)
    img[mortar] = (190, 185, 175)
    return img * (1.0 + 0.25 * _value_noise(rng, s, (32, 128, 512))[..., None])


def _poster_texture(rng, m: Material, s: int) -> np.ndarray:
    img = _noise_texture(rng, m, s) * 0.9 + 10
    n_posters = int(rng.integers(5, 10))
    for _ in range(n_posters):
        w, h = int(rng.integers(60, 180)), int(rng.integers(80, 220))
        x, y = int(rng.integers(0, s - w)), int(rng.integers(0, s - h))
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        pattern = int(rng.integers(0, 4))
        c1, c2 = rng.uniform(20, 240, 3), rng.uniform(20, 240, 3)
        if pattern == 0:  # stripes at a random angle
            a = rng.uniform(0, np.pi)
            t = (np.sin((xx * np.cos(a) + yy * np.sin(a)) / rng.uniform(3, 9)) > 0)[..., None]
        elif pattern == 1:  # checkers
            k = int(rng.integers(6, 20))
            t = (((xx // k) + (yy // k)) % 2 == 1)[..., None]
        elif pattern == 2:  # blobs
            t = (_value_noise(rng, 256, (8, 32))[:h, :w] > 0)[..., None]
        else:  # gradient with circles
            t = np.zeros((h, w, 1), bool)
            for _ in range(int(rng.integers(3, 8))):
                cx, cy, r = rng.uniform(0, w), rng.uniform(0, h), rng.uniform(5, 30)
                t |= (((xx - cx) ** 2 + (yy - cy) ** 2) < r * r)[..., None]
        patch = np.where(t, c1, c2).astype(np.float32)
        patch[:3], patch[-3:], patch[:, :3], patch[:, -3:] = 250, 250, 250, 250
        img[y : y + h, x : x + w] = patch
    return img


def _tiles_texture(rng, m: Material, s: int) -> np.ndarray:
    tile = 64  # 38 cm at 6 mm/texel
    img = np.zeros((s, s, 3), np.float32)
    base = np.asarray(m.color, np.float32)
    for r in range(s // tile):
        for c in range(s // tile):
            img[r * tile : (r + 1) * tile, c * tile : (c + 1) * tile] = base * rng.uniform(0.8, 1.15)
    grout = ((np.arange(s) % tile) < 3)
    img[grout, :] = (90, 88, 85)
    img[:, grout] = (90, 88, 85)
    return img * (1.0 + 0.25 * _value_noise(rng, s, (16, 64, 256))[..., None])


def _wood_texture(rng, m: Material, s: int) -> np.ndarray:
    warp = _value_noise(rng, s, (4, 16)) * 40
    yy = np.mgrid[0:s, 0:s][0].astype(np.float32)
    grain = np.sin((yy + warp) * 2 * np.pi / rng.uniform(10, 20))
    fine = _value_noise(rng, s, (64, 256))
    return _shade(m.color, 0.6 * grain + 0.4 * fine, 0.25)


def _carpet_texture(rng, m: Material, s: int) -> np.ndarray:
    n = _value_noise(rng, s, (8, 64, 256, 512))
    return _shade(m.color, n, 0.45)


def _dark_texture(rng, m: Material, s: int) -> np.ndarray:
    n = _value_noise(rng, s, (2, 8))
    return _shade(m.color, n, 0.5)


def _glass_texture(rng, m: Material, s: int) -> np.ndarray:
    yy, xx = np.mgrid[0:s, 0:s].astype(np.float32)
    streak = np.sin((xx + 0.5 * yy) * 2 * np.pi / s * 3)
    return _shade(m.color, 0.4 * streak + 0.2 * _value_noise(rng, s, (4, 16)), 0.3)


_GENERATORS = {
    "noise": _noise_texture,
    "plain": _plain_texture,
    "brick": _brick_texture,
    "poster": _poster_texture,
    "tiles": _tiles_texture,
    "wood": _wood_texture,
    "carpet": _carpet_texture,
    "dark": _dark_texture,
    "glass": _glass_texture,
}


@lru_cache(maxsize=64)
def texture(name: str, seed: int) -> np.ndarray:
    """The (S, S, 3) uint8 texture of material ``name`` for ``seed`` (deterministic, cached)."""
    m = MATERIALS[name]
    key = int.from_bytes(name.encode()[:8].ljust(8, b"\0"), "little")
    rng = np.random.default_rng([seed & 0xFFFFFFFF, key & 0xFFFFFFFF, key >> 32])
    img = _GENERATORS[m.kind](rng, m, TEXTURE_SIZE)
    img = np.clip(img, 0, 255).astype(np.uint8)
    img.setflags(write=False)
    return img


def atlas(names: list[str], seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Textures of ``names`` stacked for the renderer.

    Returns ``(textures (M, S, S, 3) uint8, texel_m (M,) float64, ir (M,) float64 IR
    reflectivity, 0 for glass)``.
    """
    tex = np.stack([texture(n, seed) for n in names])
    texel = np.array([MATERIALS[n].texel_m for n in names], np.float64)
    ir = np.array([0.0 if MATERIALS[n].glass else MATERIALS[n].ir for n in names], np.float64)
    return tex, texel, ir

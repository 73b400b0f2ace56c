"""Sensor noise models: a Kinect-like structured-light depth camera and an SR4000-like
time-of-flight camera.

Random numbers come from a :class:`NoiseBank`: a fixed power-of-two-long array of standard normal
and uniform numbers drawn once from the seed; each frame reads it from a fresh random offset, so
frames are reproducible for a seed, differ from frame to frame, and cost no random generation.

Kinect (structured light, Khoshelham & Oude Elberink 2012): depth z = f·b / D from the disparity D
(px) between the IR camera and the projector (baseline b = 7.5 cm). The disparity is measured
with noise σ_D = 1/16 px and quantised to 1/8 px, so the depth error and its quantisation step
grow with z² (σ_z ≈ 1.4 mm·z² at f = 525 px). Holes: where the projector cannot see the surface
(its shadow beside the left edges of foreground objects, computed exactly row by row), at depth
discontinuities (the correlation window straddles two surfaces), on dark (IR reflectivity below
0.15) and glass surfaces, at grazing incidence, increasingly beyond 3.5 m, and outside the
0.5–4.5 m range.

SR4000 (continuous-wave ToF, 30 MHz, unambiguous range 5 m): the amplitude A falls as
ρ·cos θ / r²; the range noise σ_r ∝ 1/A (≈ 5 mm at A = 1500, white wall at 2 m), plus a ±4 mm
"wiggling" error periodic in r; ranges beyond 5 m wrap around (phase ambiguity); pixels straddling
a depth edge mix the two ranges (flying pixels); confidence = A/(A + 300) lowered on flying pixels,
0 where nothing returns or A saturates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .bands import INLINE, RowBands

__all__ = ["NoiseBank", "KinectModel", "ToFModel", "kinect_depth", "tof_measure"]


class NoiseBank:
    """2^``bits`` standard normal and uniform [0, 1) float32 numbers drawn from ``seed``."""

    def __init__(self, seed: int, bits: int = 21):
        rng = np.random.default_rng([seed, 0x5EED])
        self.normal = rng.standard_normal(1 << bits).astype(np.float32)
        self.uniform = rng.random(1 << bits, dtype=np.float32)
        self.size = 1 << bits

    def offset(self, rng: np.random.Generator) -> int:
        """A random read offset for one use."""
        return int(rng.integers(0, self.size))


@dataclass(frozen=True)
class KinectModel:
    """Parameters of the structured-light depth model (see the module docstring)."""

    baseline_m: float = 0.075
    disparity_sigma_px: float = 1 / 16
    disparity_step_px: float = 1 / 8
    min_depth_m: float = 0.5
    max_depth_m: float = 4.5
    dark_ir: float = 0.15
    edge_jump: float = 0.04
    edge_dropout: float = 0.6
    grazing_cos: float = 0.15
    far_start_m: float = 3.5


@numba.njit(cache=True, nogil=True)
def _kinect(z, cos_i, ir, fx, b, sig_d, step_d, zmin, zmax, dark, jump, p_edge, graze, far, normal, uniform, off_n, off_u,
            out, v0, v1):
    """Rows [v0, v1) of the measured depth, written into ``out`` (zeroed)."""
    height, width = z.shape
    nmask = normal.size - 1
    umask = uniform.size - 1
    fb = fx * b
    for v in range(v0, v1):
        # projector shadow: pixel u is hidden from the projector (at +b along x) when some
        # pixel u' > u has D(u') − u' ≥ D(u) − u, i.e. is nearer and crosses its projector ray
        best = -1e30
        for u in range(width - 1, -1, -1):
            d = fb / z[v, u] if z[v, u] > 0 else 0.0
            key = d - u
            shadowed = best > key + 0.5
            if key > best:
                best = key
            zz = z[v, u]
            if zz <= 0 or shadowed:
                continue
            k = v * width + u
            p = 0.0
            # depth discontinuity among the 4-neighbours
            lim = jump * zz
            if (u > 0 and abs(z[v, u - 1] - zz) > lim) or (u < width - 1 and abs(z[v, u + 1] - zz) > lim) or (
                v > 0 and abs(z[v - 1, u] - zz) > lim) or (v < height - 1 and abs(z[v + 1, u] - zz) > lim):
                p = p_edge
            if ir[v, u] < dark:
                p = max(p, 1.0 - ir[v, u] / dark)
            if cos_i[v, u] < graze:
                p = max(p, 1.0 - cos_i[v, u] / graze)
            if zz > far:
                p = max(p, min(1.0, 0.3 * (zz - far) ** 2))
            if uniform[(off_u + k) & umask] < p:
                continue
            dn = d + sig_d * normal[(off_n + k) & nmask]
            dq = np.floor(dn / step_d + 0.5) * step_d
            if dq <= 0:
                continue
            zm = fb / dq
            if zm < zmin or zm > zmax:
                continue
            out[v, u] = zm


def kinect_depth(depth: np.ndarray, cos_incidence: np.ndarray, ir: np.ndarray, fx: float, model: KinectModel,
                 bank: NoiseBank, rng, bands: RowBands = INLINE) -> np.ndarray:
    """Kinect-like measured depth (H, W) float32 m, 0 = hole, from the noise-free ``depth``
    (in row bands on several threads with ``bands``)."""
    out = np.zeros(depth.shape, np.float32)
    args = (
        depth, cos_incidence, ir, float(fx), model.baseline_m, model.disparity_sigma_px, model.disparity_step_px,
        model.min_depth_m, model.max_depth_m, model.dark_ir, model.edge_jump, model.edge_dropout,
        model.grazing_cos, model.far_start_m, bank.normal, bank.uniform, bank.offset(rng), bank.offset(rng), out,
    )
    bands.run(lambda v0, v1: _kinect(*args, v0, v1), depth.shape[0])
    return out


@dataclass(frozen=True)
class ToFModel:
    """Parameters of the SR4000-like model (see the module docstring). Amplitude in SR4000
    units (a white wall at 2 m gives about 1500; it saturates at 20000)."""

    amplitude_gain: float = 12000.0
    ambient: float = 20.0
    saturation: float = 20000.0
    range_sigma_at_ref_m: float = 0.005
    reference_amplitude: float = 1500.0
    max_sigma_m: float = 0.3
    wiggle_m: float = 0.004
    ambiguity_m: float = 5.0
    wrap: bool = True
    confidence_half: float = 300.0
    min_range_m: float = 0.1
    edge_jump: float = 0.05


@numba.njit(cache=True)
def _tof(depth, cos_i, ir, ray_norm, noise, gain, ambient, saturation, sigma_ref, amp_ref, sigma_max, wiggle,
         ambiguity, wrap, conf_half, r_min, jump, normal, uniform, off_n, off_u):
    height, width = depth.shape
    nmask = normal.size - 1
    umask = uniform.size - 1
    rng_out = np.zeros((height, width), np.float32)
    amp_out = np.zeros((height, width), np.float32)
    conf_out = np.zeros((height, width), np.float32)
    for v in range(height):
        for u in range(width):
            z = depth[v, u]
            k = v * width + u
            if z <= 0:
                amp_out[v, u] = ambient
                continue
            r = z * ray_norm[v, u]
            a = gain * ir[v, u] * cos_i[v, u] / max(r, 0.05) ** 2
            scale = 1.0
            if noise:
                a = a * (1.0 + 0.02 * normal[(off_n + 4 * k) & nmask]) + np.sqrt(max(a, 0.0)) * normal[(off_n + 4 * k + 1) & nmask]
                # flying pixel: mix with the first neighbour across a depth edge
                other = -1.0
                for dv, du in ((0, -1), (0, 1), (-1, 0), (1, 0)):
                    vv, uu = v + dv, u + du
                    if 0 <= vv < height and 0 <= uu < width and depth[vv, uu] > 0:
                        rn = depth[vv, uu] * ray_norm[vv, uu]
                        if abs(rn - r) > jump * max(r, 0.1):
                            other = rn
                            break
                if other > 0:
                    mix = uniform[(off_u + k) & umask]
                    r = mix * r + (1.0 - mix) * other
                    scale = 0.3
                sigma = min(sigma_ref * amp_ref / max(a, 1.0), sigma_max)
                r = r + sigma * normal[(off_n + 4 * k + 2) & nmask] + wiggle * np.sin(2 * np.pi * r / (ambiguity / 4))
            a = min(max(a + ambient, 0.0), saturation)
            amp_out[v, u] = a
            if wrap:
                r = r % ambiguity
            if a >= saturation or r <= r_min:
                continue
            rng_out[v, u] = r
            conf_out[v, u] = min(max(scale * a / (a + conf_half), 0.0), 1.0)
    return rng_out, amp_out, conf_out


def tof_measure(
    depth: np.ndarray,
    cos_incidence: np.ndarray,
    ir: np.ndarray,
    ray_norm: np.ndarray,
    model: ToFModel,
    bank: NoiseBank,
    rng: np.random.Generator,
    noise: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SR4000-like measurement from the noise-free ``depth`` (H, W) m.

    ``ray_norm`` (H, W): length of each pixel's camera ray with z = 1 (range = depth × norm).
    Returns ``(range_m, amplitude, confidence)``: measured radial range (0 = none), amplitude
    (SR4000 units) and confidence in [0, 1].
    """
    m = model
    return _tof(
        depth, cos_incidence, ir, ray_norm, bool(noise), m.amplitude_gain, m.ambient, m.saturation,
        m.range_sigma_at_ref_m, m.reference_amplitude, m.max_sigma_m, m.wiggle_m, m.ambiguity_m, bool(m.wrap),
        m.confidence_half, m.min_range_m, m.edge_jump, bank.normal, bank.uniform, bank.offset(rng), bank.offset(rng),
    )

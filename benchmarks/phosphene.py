"""Phosphene rendering speed and fidelity.

* frames/s, state → 480×480 display image, Chess-Floor mode, N_p = 1862 (paper-1862 preset), on
  known-geometry corridor states of a camera walking down a corridor (tests/phosphene/scenes.py);
* the same figure for every mode;
* pulse2percept 0.11's ScoreboardModel on a 43 × 43 electrode grid (100 µm pitch, ρ = 100 µm)
  sampled on the 480 × 480 grid xrange = yrange = (−11.975°, 11.975°), step 0.05°, against our
  renderer with the same electrodes: our phosphenes sit where pulse2percept's visual-field map
  (Watson 2014) puts the electrodes, with σ in degrees = ρ × the map's local scale; the stimulus
  is our Chess-Floor intensities on that grid. Reported: the speed ratio (pulse2percept's
  ``predict_percept`` time over our whole state → image time) and the normalised
  cross-correlation of the two percepts.

    .venv/bin/python benchmarks/phosphene.py [--frames N] [--repeats R] [--json]

With ``--json`` the last line is {"fps", "pulse2percept_ratio", "ncc", "modes": {MODE: fps}}.
Needs the ``bench`` extra (pulse2percept); without it the pulse2percept figures are null.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "plugins"))

from navaid_plugins.phosphene import MODE_NAMES, PhospheneConfig, PhospheneRenderer  # noqa: E402
from navaid_plugins.phosphene.phosphene_map import FWHM_PER_SIGMA, PhospheneMap  # noqa: E402
from navaid_plugins.phosphene.sprites import DisplayGeometry  # noqa: E402
from tests.phosphene.scenes import corridor_state  # noqa: E402

P2P_SHAPE = (43, 43)
P2P_PITCH_UM = 100.0
P2P_RHO_UM = 100.0
P2P_RANGE_DEG = (-11.975, 11.975)
P2P_STEP_DEG = 0.05


def walk(frames: int, images: bool) -> list:
    """States of a camera walking 2 m down the corridor."""
    return [corridor_state(x=2.0 * i / max(frames - 1, 1), index=i, images=images) for i in range(frames)]


def fps_of(renderer: PhospheneRenderer, states: list, repeats: int) -> float:
    """State → image rate (frames/s): 1 / the median frame time over ``repeats`` passes (the
    median keeps other processes' time slices on the shared cores out of the figure)."""
    renderer.render(states[0])  # compile / warm caches
    times = []
    for _ in range(repeats):
        for s in states:
            t0 = time.perf_counter()
            renderer.render(s)
            times.append(time.perf_counter() - t0)
    return 1.0 / statistics.median(times)


def ncc(a: np.ndarray, b: np.ndarray) -> float:
    """Zero-mean normalised cross-correlation of two images."""
    a = a.astype(np.float64).ravel() - a.mean()
    b = b.astype(np.float64).ravel() - b.mean()
    return float(a @ b / np.sqrt((a @ a) * (b @ b)))


def pulse2percept_comparison(states: list, repeats: int) -> dict | None:
    """Speed ratio and NCC against pulse2percept's ScoreboardModel (None without it)."""
    try:
        from pulse2percept.implants import ElectrodeGrid, Implant
        from pulse2percept.models.retina import ScoreboardModel
    except ImportError:
        return None
    implant = Implant(ElectrodeGrid(P2P_SHAPE, P2P_PITCH_UM))
    model = ScoreboardModel(
        implant, rho=P2P_RHO_UM, xrange=P2P_RANGE_DEG, yrange=P2P_RANGE_DEG, step=P2P_STEP_DEG, verbose=False
    )
    model.build()
    vfm = model.spatial.visual_field_map
    electrodes = list(implant.electrode_array.electrodes.values())
    x_um = np.array([e.x for e in electrodes], dtype=np.float64)
    y_um = np.array([e.y for e in electrodes], dtype=np.float64)
    x_deg, y_deg = vfm.ret_to_dva(x_um, y_um)
    h = 1.0  # µm, for the map's local Jacobian
    xdx, ydx = vfm.ret_to_dva(x_um + h, y_um)
    xdy, ydy = vfm.ret_to_dva(x_um, y_um + h)
    det = np.abs((xdx - x_deg) * (ydy - y_deg) - (xdy - x_deg) * (ydx - y_deg)) / h**2
    sigma_deg = P2P_RHO_UM * np.sqrt(det)
    extent = P2P_RANGE_DEG[1] - P2P_RANGE_DEG[0] + P2P_STEP_DEG
    phosphenes = PhospheneMap(np.column_stack([x_deg, y_deg]), sigma_deg * FWHM_PER_SIGMA, (extent, extent))
    display = DisplayGeometry.from_ranges(P2P_RANGE_DEG, P2P_RANGE_DEG, P2P_STEP_DEG)
    ours = PhospheneRenderer(PhospheneConfig(mode="chess-floor"), phosphenes, display)
    stim = ours.intensities(states[len(states) // 2])
    our_percept = ours.sprites.render_float(stim)
    # ours first: pulse2percept's OpenMP threads keep spinning on the cores for a while after
    # each call, which would slow whatever is timed right after them
    our_fps = fps_of(ours, states, repeats)
    render_times = []
    for _ in range(20):
        t0 = time.perf_counter()
        ours.sprites.render_float(stim)
        render_times.append(time.perf_counter() - t0)
    p2p_times = []
    for _ in range(max(1, min(repeats, 3))):
        t0 = time.perf_counter()
        percept = model.predict_percept(stim)
        p2p_times.append(time.perf_counter() - t0)
    p2p_percept = np.asarray(percept.data)[:, :, 0]
    p2p_s = statistics.median(p2p_times)
    return {
        "electrodes": len(electrodes),
        "grid": list(p2p_percept.shape),
        "p2p_s": p2p_s,
        "ours_state_to_image_s": 1.0 / our_fps,
        "ours_render_only_s": statistics.median(render_times),
        "ratio": p2p_s * our_fps,
        "ratio_render_only": p2p_s / statistics.median(render_times),
        "ncc": ncc(our_percept, p2p_percept),
        "shapes_match": our_percept.shape == p2p_percept.shape,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=120, help="states per pass")
    parser.add_argument("--repeats", type=int, default=5, help="passes (median reported)")
    parser.add_argument("--json", action="store_true", help="print a JSON line last")
    args = parser.parse_args()

    geometry_states = walk(args.frames, images=False)
    image_states = walk(max(10, args.frames // 4), images=True)
    chess = PhospheneRenderer(PhospheneConfig(mode="chess-floor", preset="paper-1862"))
    fps = fps_of(chess, geometry_states, args.repeats)
    modes = {}
    for mode in MODE_NAMES:
        renderer = PhospheneRenderer(PhospheneConfig(mode=mode, preset="paper-1862"))
        modes[mode] = fps_of(renderer, image_states, args.repeats)
    p2p = pulse2percept_comparison(geometry_states, args.repeats)

    rows = [(f"chess-floor fps, N_p = {len(chess.map)}, 480×480 (median of {args.repeats})", f"{fps:.0f}")]
    rows += [(f"  {mode} fps (with RGB-D images)", f"{v:.0f}") for mode, v in modes.items()]
    if p2p is None:
        rows.append(("pulse2percept", "not installed (pip install -e '.[bench]')"))
    else:
        rows += [
            (f"pulse2percept ScoreboardModel, {p2p['electrodes']} electrodes, grid {p2p['grid']}", f"{p2p['p2p_s']:.3f} s/frame"),
            ("ours on the same grid, state → image", f"{1e3 * p2p['ours_state_to_image_s']:.2f} ms/frame"),
            ("ours on the same grid, sprites only", f"{1e3 * p2p['ours_render_only_s']:.2f} ms/frame"),
            ("speed ratio (state → image)", f"{p2p['ratio']:.0f}×"),
            ("speed ratio (sprites only)", f"{p2p['ratio_render_only']:.0f}×"),
            ("NCC of the two percepts", f"{p2p['ncc']:.4f}"),
        ]
    width = max(len(r[0]) for r in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    if args.json:
        print(
            json.dumps(
                {
                    "fps": round(fps, 1),
                    "pulse2percept_ratio": None if p2p is None else round(p2p["ratio"], 1),
                    "ncc": None if p2p is None else round(p2p["ncc"], 5),
                    "modes": {m: round(v, 1) for m, v in modes.items()},
                }
            )
        )


if __name__ == "__main__":
    main()

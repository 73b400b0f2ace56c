"""Golden phosphene images of the eight modes on fixed sim frames (tests/phosphene/golden/).

The sim frames themselves are stored too (golden/frames/: colour PNG, depth PNG in mm, truth
JSON, at half resolution), so the goldens test the phosphene modes, not the sim's current scenes.
After an intended change of the phosphene renderer:

    .venv/bin/python -m tests.phosphene.golden_images --regenerate

and, to take new frames from the sim first (needs the sim plugin):

    .venv/bin/python -m tests.phosphene.golden_images --regenerate --refresh-frames

Review the PNGs before committing them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from navaid import Frame, Intrinsics
from navaid_plugins.phosphene import MODE_NAMES, PhospheneConfig, PhospheneRenderer

from .sim_states import truth_state

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
FRAME_DIR = GOLDEN_DIR / "frames"
#: (scene, frame index) of the fixed sim frames (noise-free straight walks, seed 0)
FRAMES = [("doorway", 30), ("office", 20)]
DISPLAY = 240
SCALE = 0.5  # stored frames are half the sim's 640 × 480


def _stem(scene: str, index: int) -> str:
    return f"{scene}-{index:03d}"


def store_frames() -> None:
    """Render the fixed frames with the sim and store them (half resolution)."""
    from .sim_states import sim_frames

    FRAME_DIR.mkdir(parents=True, exist_ok=True)
    for scene in sorted({s for s, _ in FRAMES}):
        wanted = [i for s, i in FRAMES if s == scene]
        for index, frame in sim_frames(scene, wanted).items():
            K = frame.intrinsics.scaled(SCALE)
            color = cv2.resize(frame.color, (K.width, K.height), interpolation=cv2.INTER_AREA)
            depth = cv2.resize(frame.depth, (K.width, K.height), interpolation=cv2.INTER_NEAREST)
            stem = FRAME_DIR / _stem(scene, index)
            cv2.imwrite(f"{stem}-color.png", cv2.cvtColor(color, cv2.COLOR_RGB2BGR))
            cv2.imwrite(f"{stem}-depth.png", np.rint(depth * 1000.0).astype(np.uint16))
            t = frame.truth
            truth = {
                "intrinsics": K.to_json(),
                "timestamp": frame.timestamp,
                "world_from_camera": np.asarray(t["world_from_camera"]).tolist(),
                "floor_plane_camera": np.asarray(t["floor_plane_camera"]).tolist(),
                "free_space_abs": np.asarray(t["free_space_abs"]).tolist(),
                "obstacles": [
                    {"label": o["label"], "footprint_abs": np.asarray(o["footprint_abs"]).tolist(), "height": o["height"], "z_min": o["z_min"]}
                    for o in t["obstacles"]
                ],
            }
            Path(f"{stem}-truth.json").write_text(json.dumps(truth, indent=1))


def load_frame(scene: str, index: int) -> Frame:
    """A stored fixed frame with its truth (depth in metres, 0 = invalid)."""
    stem = FRAME_DIR / _stem(scene, index)
    truth = json.loads(Path(f"{stem}-truth.json").read_text())
    color = cv2.cvtColor(cv2.imread(f"{stem}-color.png", cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    depth = cv2.imread(f"{stem}-depth.png", cv2.IMREAD_UNCHANGED).astype(np.float32) / 1000.0
    K = truth.pop("intrinsics")
    K["distortion"] = tuple(K.get("distortion", ()))
    return Frame(index=index, timestamp=truth.pop("timestamp"), intrinsics=Intrinsics(**K), color=color, depth=depth, truth=truth)


def render_all() -> dict[str, np.ndarray]:
    """golden file name → phosphene image, for every mode on every stored frame."""
    images = {}
    for scene, index in FRAMES:
        state = truth_state(load_frame(scene, index))
        for mode in MODE_NAMES:
            cfg = PhospheneConfig(mode=mode, display_width=DISPLAY, display_height=DISPLAY, focal_px=400.0)
            images[f"{_stem(scene, index)}-{mode}.png"] = PhospheneRenderer(cfg).render(state)
    return images


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--regenerate", action="store_true", help="overwrite the golden PNGs")
    parser.add_argument("--refresh-frames", action="store_true", help="first re-render the stored sim frames")
    args = parser.parse_args()
    if not args.regenerate:
        parser.error("pass --regenerate to overwrite tests/phosphene/golden/")
    if args.refresh_frames:
        store_frames()
    for name, image in render_all().items():
        cv2.imwrite(str(GOLDEN_DIR / name), image)
        print(GOLDEN_DIR / name)


if __name__ == "__main__":
    main()

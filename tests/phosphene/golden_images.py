"""Golden phosphene images of the eight modes on fixed sim frames (tests/phosphene/golden/).

Regenerate after an intended change with

    .venv/bin/python -m tests.phosphene.golden_images --regenerate

and review the PNGs before committing them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from navaid_plugins.phosphene import MODE_NAMES, PhospheneConfig, PhospheneRenderer

from .sim_states import sim_frames, truth_state

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
#: (scene, frame index) of the fixed sim frames
FRAMES = [("doorway", 30), ("office", 20)]
DISPLAY = 240


def render_all() -> dict[str, np.ndarray]:
    """golden file name → phosphene image, for every mode on every fixed frame."""
    images = {}
    for scene in sorted({s for s, _ in FRAMES}):
        wanted = [i for s, i in FRAMES if s == scene]
        for index, frame in sim_frames(scene, wanted).items():
            state = truth_state(frame)
            for mode in MODE_NAMES:
                cfg = PhospheneConfig(mode=mode, display_width=DISPLAY, display_height=DISPLAY, focal_px=400.0)
                images[f"{scene}-{index:03d}-{mode}.png"] = PhospheneRenderer(cfg).render(state)
    return images


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--regenerate", action="store_true", help="overwrite the golden PNGs")
    args = parser.parse_args()
    if not args.regenerate:
        parser.error("pass --regenerate to overwrite tests/phosphene/golden/")
    import cv2

    GOLDEN_DIR.mkdir(exist_ok=True)
    for name, image in render_all().items():
        cv2.imwrite(str(GOLDEN_DIR / name), image)
        print(GOLDEN_DIR / name)


if __name__ == "__main__":
    main()

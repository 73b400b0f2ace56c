"""Golden images: the eight modes on fixed noise-free sim frames stored in golden/frames/, with the
sim's ground truth as the scene fields.

A real change in a mode (a phosphene or more switching level) moves hundreds of display pixels
by 64 grey levels or more; the tolerance admits only float-level differences. Regenerate with
``.venv/bin/python -m tests.phosphene.golden_images --regenerate`` after an intended change.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from .golden_images import FRAMES, GOLDEN_DIR, render_all

#: at most this fraction of pixels may differ by more than 16 grey levels (one phosphene of the
#: 240 × 240 display covers about 0.2 % of it)
MAX_CHANGED_FRACTION = 0.0005


@pytest.fixture(scope="module")
def rendered():
    return render_all()


def test_every_mode_on_every_frame_has_a_golden(rendered):
    assert len(rendered) == 8 * len(FRAMES)
    missing = [name for name in rendered if not (GOLDEN_DIR / name).exists()]
    assert not missing, f"missing goldens {missing}; run .venv/bin/python -m tests.phosphene.golden_images --regenerate"


@pytest.mark.parametrize("scene,index", FRAMES)
def test_images_match_the_goldens(rendered, scene, index):
    for name in sorted(n for n in rendered if n.startswith(f"{scene}-{index:03d}-")):
        golden = cv2.imread(str(GOLDEN_DIR / name), cv2.IMREAD_UNCHANGED)
        image = rendered[name]
        assert golden.shape == image.shape, name
        diff = np.abs(golden.astype(int) - image.astype(int))
        changed = float((diff > 16).mean())
        assert changed <= MAX_CHANGED_FRACTION, f"{name}: {changed:.2%} of the pixels changed"
        assert golden.max() > 0, f"{name}: the golden is blank"


def test_the_chess_modes_show_white_and_gray_squares(rendered):
    for scene, index in FRAMES:
        for mode in ("chess-floor", "chess-floor-wall-obstacles"):
            image = rendered[f"{scene}-{index:03d}-{mode}.png"]
            assert (image == 255).mean() > 0.01 and ((image > 100) & (image < 200)).mean() > 0.01

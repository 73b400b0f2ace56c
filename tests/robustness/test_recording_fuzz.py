"""Property-based tests of the recording readers: truncated and corrupted MCAP files, TUM
folders with mutated rgb.txt/depth.txt/groundtruth.txt/accelerometer.txt and truncated PNGs.
Only the documented outcomes occur: a SensorError at open, or frames, with damaged ones skipped
and counted (``corrupt_frames``) and truncation reported (``lost``); never another exception,
and never a frame that differs from what was recorded."""

from __future__ import annotations

import shutil
import struct
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navaid import SensorError
from navaid.recording import RecordingWriter
from navaid_plugins.recording import RecordingSensor
from tests.recording.synthetic import full_frame, regular_tum_folder

from .budget import examples

FUZZ = settings(max_examples=examples(80), deadline=None, suppress_health_check=[HealthCheck.too_slow])
FRAMES = 4


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> tuple[bytes, list, list[int]]:
    """(file bytes, original frames, end offset of each frame's chunk record)."""
    path = tmp_path_factory.mktemp("rec") / "r.mcap"
    frames = [full_frame(k) for k in range(FRAMES)]
    with RecordingWriter(path, {"name": "fuzz", "sensor": {"plugin": "memory"}}) as writer:
        for frame in frames:
            writer.write(frame)
    data = path.read_bytes()
    ends, pos = [], 8
    while pos < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        pos += 9 + length
        if opcode == 0x06:
            ends.append(pos)
    assert len(ends) == FRAMES
    return data, frames, ends


def replay(data: bytes, suffix: str = ".mcap") -> tuple[list, dict] | None:
    """Frames and stats of ``data`` read by the recording sensor; None on a SensorError."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"r{suffix}"
        path.write_bytes(data)
        try:
            sensor = RecordingSensor(RecordingSensor.Config(path=str(path)))
        except SensorError:
            return None
        try:
            sensor.open()
            frames = list(iter(sensor.read, None))
        except SensorError:
            return None
        finally:
            sensor.close()
        return frames, dict(sensor.stats())


def same(a, b) -> bool:
    """Bit-for-bit the same recorded frame."""
    return (
        a.timestamp == b.timestamp
        and a.receive_time == b.receive_time
        and np.array_equal(a.color, b.color)
        and np.array_equal(a.depth.view(np.uint32), b.depth.view(np.uint32))
        and np.array_equal(a.points.view(np.uint32), b.points.view(np.uint32))
        and a.imu == b.imu
        and np.array_equal(a.ground_truth_pose, b.ground_truth_pose)
        and np.array_equal(a.truth["labels"], b.truth["labels"])
    )


def delivered_originals(frames, originals) -> list[int]:
    """Indices of the originals the replayed frames are, in order; fails on any other frame."""
    out = []
    for frame in frames:
        matches = [k for k, o in enumerate(originals) if same(frame, o)]
        assert matches, f"frame {frame.index} (t={frame.timestamp}) is not one that was recorded"
        out.append(matches[0])
    assert out == sorted(out) and len(set(out)) == len(out)
    return out


@FUZZ
@given(st.data())
def test_truncated_mcap_replays_every_whole_frame(recording, data):
    raw, originals, ends = recording
    cut = data.draw(st.integers(0, len(raw) - 1), label="cut")
    result = replay(raw[:cut])
    if result is None:
        assert cut < 8, "only a file without the MCAP magic is refused"
        return
    frames, stats = result
    whole = sum(end <= cut for end in ends)
    assert delivered_originals(frames, originals) == list(range(whole))
    assert stats["corrupt_frames"] == 0
    assert stats["lost"], "a truncated file says what it lost"


mutations = st.lists(
    st.tuples(st.sampled_from(["flip", "set", "insert", "delete"]), st.integers(0, 1 << 30), st.integers(0, 255)),
    min_size=1,
    max_size=8,
)


def mutate(raw: bytes, changes) -> bytes:
    b = bytearray(raw)
    for kind, where, value in changes:
        i = where % len(b)
        if kind == "flip":
            b[i] ^= 1 << (value % 8)
        elif kind == "set":
            b[i] = value
        elif kind == "insert":
            b[i:i] = bytes([value]) * (1 + value % 16)
        else:
            del b[i : i + 1 + value % 64]
    return bytes(b)


@FUZZ
@given(mutations)
def test_corrupted_mcap_skips_and_counts_damaged_frames(recording, changes):
    raw, originals, _ = recording
    result = replay(mutate(raw, changes))
    if result is None:
        return  # a SensorError (bad magic, newer version, not a navaid recording) is documented
    frames, stats = result
    delivered_originals(frames, originals)  # never a frame that was not recorded
    assert isinstance(stats["corrupt_frames"], int) and isinstance(stats["lost"], str)


@FUZZ
@given(mutations)
def test_corrupted_mcap_in_the_frame_data_only(recording, changes):
    """Damage confined to the chunks' compressed bytes: each frame is either whole or counted."""
    raw, originals, ends = recording
    b = bytearray(raw)
    for kind, where, value in changes:
        k = where % FRAMES
        start, end = (ends[k - 1] if k else 200), ends[k]
        i = end - 1 - (where >> 3) % 400  # inside the zstd data at the chunk's end
        b[max(i, start)] ^= 1 << (value % 8) or 1
    frames, stats = replay(bytes(b))
    assert len(frames) + stats["corrupt_frames"] == FRAMES
    delivered_originals(frames, originals)
    assert stats["lost"] == ""


# -- TUM folders ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tum_template(tmp_path_factory) -> Path:
    return regular_tum_folder(tmp_path_factory.mktemp("tum") / "rgbd_dataset_freiburg1_fuzz", frames=5)


line_edits = st.lists(
    st.tuples(
        st.sampled_from(["delete", "duplicate", "swap", "garble", "retime", "rename"]),
        st.integers(0, 1000),
        st.one_of(
            st.sampled_from(["nan", "inf", "-1", "1e308", "", "x", "1000.0", "#", ",", "rgb/missing.png", "depth", "../rgb.txt", "\x00"]),
            st.text(max_size=8),
            st.floats(allow_nan=True).map(repr),
        ),
    ),
    max_size=6,
)


def edit_lines(path: Path, edits) -> None:
    lines = path.read_text().splitlines()
    for kind, where, token in edits:
        if not lines:
            lines = [token]
            continue
        i = where % len(lines)
        parts = lines[i].split()
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        elif kind == "swap":
            j = (where // 7) % len(lines)
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == "garble":
            lines[i] = lines[i][: where % (len(lines[i]) + 1)] + token
        elif kind == "retime" and parts:
            lines[i] = " ".join([token, *parts[1:]])
        elif kind == "rename" and len(parts) > 1:
            lines[i] = " ".join([parts[0], token, *parts[2:]])
    path.write_text("\n".join(lines) + "\n", errors="surrogateescape")


@FUZZ
@given(
    st.dictionaries(st.sampled_from(["rgb.txt", "depth.txt", "groundtruth.txt", "accelerometer.txt"]), line_edits, max_size=4),
    st.lists(st.tuples(st.booleans(), st.integers(0, 4), st.floats(0, 1)), max_size=4),
)
def test_mutated_tum_folder(tum_template, text_edits, png_cuts):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / tum_template.name
        shutil.copytree(tum_template, folder)
        for name, edits in text_edits.items():
            edit_lines(folder / name, edits)
        for is_rgb, k, keep in png_cuts:  # truncate a PNG to a fraction of its bytes
            files = sorted((folder / ("rgb" if is_rgb else "depth")).iterdir())
            data = files[k].read_bytes()
            files[k].write_bytes(data[: int(len(data) * keep)])
        try:
            sensor = RecordingSensor(RecordingSensor.Config(path=str(folder)))
        except SensorError:
            return
        expected = sensor.expected_frames()
        sensor.open()
        frames = list(iter(sensor.read, None))
        sensor.close()
        corrupt = sensor.stats()["corrupt_frames"]
        assert len(frames) + corrupt == expected, "every paired frame is either delivered or counted"
        times = [f.timestamp for f in frames]
        assert times == sorted(times)
        for frame in frames:
            assert frame.color.shape[:2] == frame.depth.shape and frame.depth.dtype == np.float32
        if not png_cuts and not {"rgb.txt", "depth.txt"} & set(text_edits):
            assert corrupt == 0 and len(frames) == 5

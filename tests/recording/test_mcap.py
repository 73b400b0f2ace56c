"""The native MCAP recording: lossless round trip of every stream, exact timestamps, the
attachments and metadata, interoperability with the mcap library's reader, and replay of
truncated and damaged files up to the last whole frame."""

from __future__ import annotations

import json
import struct

import cv2
import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from navaid import Frame, SensorError
from navaid.recording import FORMAT_VERSION, RecordingError, RecordingReader, RecordingWriter
from navaid_plugins.recording import RecordingSensor, detect_format

from .synthetic import INTRINSICS, TUM_SCALE, full_frame

PROFILE = {"name": "unit", "sensor": {"plugin": "memory", "depth_scale": 0.0002}, "estimators": []}


def write(path, frames, **kwargs) -> None:
    with RecordingWriter(path, PROFILE, **kwargs) as writer:
        for frame in frames:
            writer.write(frame)
    assert writer.frames_written == len(frames)


def read(path) -> tuple[RecordingReader, list[Frame]]:
    reader = RecordingReader(path)
    frames = list(reader.frames())
    reader.close()
    return reader, frames


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32)


def test_round_trip_of_every_stream_is_lossless(tmp_path):
    originals = [full_frame(k) for k in range(3)]
    write(tmp_path / "r.mcap", originals)
    reader, frames = read(tmp_path / "r.mcap")
    assert reader.corrupt_frames == 0 and reader.lost == "" and reader.expected_frames == 3
    for a, b in zip(originals, frames):
        assert b.timestamp == a.timestamp and b.receive_time == a.receive_time
        assert b.intrinsics == a.intrinsics
        np.testing.assert_array_equal(b.color, a.color)
        np.testing.assert_array_equal(bits(b.depth), bits(a.depth))
        for name in ("amplitude", "confidence", "points"):
            np.testing.assert_array_equal(bits(getattr(b, name)), bits(getattr(a, name)))
        assert b.imu == a.imu
        np.testing.assert_array_equal(b.ground_truth_pose, a.ground_truth_pose)
        np.testing.assert_array_equal(b.truth["labels"], a.truth["labels"])
        assert b.truth["labels"].dtype == np.uint8
        assert b.truth["label_names"] == {1: "wall", 2: "ground"}
        np.testing.assert_array_equal(b.truth["obstacles"][0]["footprint_abs"], np.ones((4, 2)))
        assert b.truth["obstacles"][0]["height"] == 0.4


def test_depth_is_16_bit_png_with_the_scale_in_the_channel_metadata(tmp_path):
    write(tmp_path / "r.mcap", [full_frame(0)])
    with open(tmp_path / "r.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    depth = next(c for c in summary.channels.values() if c.topic == "/depth")
    assert depth.message_encoding == "navaid-depth"
    assert np.float32(float(depth.metadata["depth_scale"])) == TUM_SCALE  # the profile's 0.0002
    with open(tmp_path / "r.mcap", "rb") as f:
        _, _, message = next(make_reader(f).iter_messages(topics=["/depth"]))
    assert message.data[:8] == b"\x89PNG\r\n\x1a\n"


def test_depth_not_on_a_16_bit_grid_is_stored_as_raw_float32(tmp_path):
    frame = full_frame(0)
    frame.depth = frame.depth + np.float32(1e-5)  # off every candidate grid
    write(tmp_path / "r.mcap", [frame])
    _, (back,) = read(tmp_path / "r.mcap")
    np.testing.assert_array_equal(bits(back.depth), bits(frame.depth))
    record = json.loads(_messages(tmp_path / "r.mcap", "/frame")[0].data)
    assert record["streams"]["depth"] == {"encoding": "f32le", "shape": [24, 32]}


def test_jpeg_colour_is_compact_and_close(tmp_path):
    rng = np.random.default_rng(1)
    big = [full_frame(k, size=(96, 128)) for k in range(2)]
    for frame in big:  # a photo-like image: smooth shading plus sensor noise
        shading = cv2.resize(rng.uniform(0, 255, (6, 8, 3)), (128, 96), interpolation=cv2.INTER_CUBIC)
        frame.color = np.clip(shading + rng.normal(0, 3, shading.shape), 0, 255).astype(np.uint8)
    write(tmp_path / "png.mcap", big)
    write(tmp_path / "jpg.mcap", big, color_format="jpeg")
    png = sum(len(m.data) for m in _messages(tmp_path / "png.mcap", "/color"))
    jpeg = sum(len(m.data) for m in _messages(tmp_path / "jpg.mcap", "/color"))
    assert jpeg < png / 2
    _, frames = read(tmp_path / "jpg.mcap")
    assert np.abs(frames[1].color.astype(int) - big[1].color).mean() < 3
    np.testing.assert_array_equal(bits(frames[1].depth), bits(big[1].depth))  # depth stays lossless


def _messages(path, topic):
    with open(path, "rb") as f:
        return [m for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def test_mcap_times_sequence_channels_and_attachments(tmp_path):
    originals = [full_frame(k) for k in range(2)]
    write(tmp_path / "r.mcap", originals)
    with open(tmp_path / "r.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "navaid"
        summary = reader.get_summary()
        topics = {c.topic for c in summary.channels.values()}
        assert topics == {"/frame", "/color", "/depth", "/amplitude", "/confidence", "/points", "/imu", "/ground_truth_pose", "/truth"}
        assert summary.statistics.chunk_count == 2  # one chunk per frame
        assert all(i.compression == "zstd" for i in summary.chunk_indexes)
        attachments = {a.name: a for a in reader.iter_attachments()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        messages = list(reader.iter_messages())
    assert yaml.safe_load(attachments["profile.yaml"].data) == PROFILE
    assert attachments["profile.yaml"].media_type == "application/yaml"
    intr = json.loads(attachments["intrinsics.json"].data)
    assert intr["fx"] == INTRINSICS.fx and intr["distortion"] == list(INTRINSICS.distortion)
    assert metadata["navaid"]["format"] == "navaid-recording"
    assert metadata["navaid"]["format_version"] == str(FORMAT_VERSION)
    for _, channel, message in messages:
        frame = originals[message.sequence]
        assert message.publish_time == round(frame.timestamp * 1e9)  # capture time
        assert message.log_time == round(frame.receive_time * 1e9)  # receive time
    assert sorted({m.sequence for _, _, m in messages}) == [0, 1]


def test_reader_exposes_profile_intrinsics_and_streams(tmp_path):
    write(tmp_path / "r.mcap", [full_frame(0)])
    reader = RecordingReader(tmp_path / "r.mcap")
    assert reader.profile == PROFILE and reader.intrinsics == INTRINSICS
    assert reader.streams == ("color", "depth", "amplitude", "confidence", "points", "imu", "ground_truth_pose", "truth")
    reader.close()


def test_recording_sensor_replays_mcap(tmp_path):
    write(tmp_path / "r.mcap", [full_frame(k) for k in range(4)])
    assert detect_format(tmp_path / "r.mcap") == "mcap"
    sensor = RecordingSensor(RecordingSensor.Config(path=str(tmp_path / "r.mcap"), start=1))
    assert set(sensor.provides) >= {"color", "depth", "imu", "ground_truth_pose", "truth"}
    assert sensor.expected_frames() == 3
    sensor.open()
    frames = [f for f in iter(sensor.read, None)]
    sensor.close()
    assert [f.index for f in frames] == [0, 1, 2]
    assert [f.timestamp for f in frames] == [full_frame(k).timestamp for k in (1, 2, 3)]


def test_config_intrinsics_replace_the_recorded_ones(tmp_path):
    write(tmp_path / "r.mcap", [full_frame(0)])
    intr = {"width": 32, "height": 24, "fx": 99.0, "fy": 98.0, "cx": 16.0, "cy": 12.0}
    sensor = RecordingSensor(RecordingSensor.Config(path=str(tmp_path / "r.mcap"), intrinsics=intr))
    assert sensor.read().intrinsics.fx == 99.0
    sensor.close()
    with pytest.raises(SensorError, match="depth_scale"):
        RecordingSensor(RecordingSensor.Config(path=str(tmp_path / "r.mcap"), depth_scale=0.001))


def _chunk_offsets(path) -> list[tuple[int, int]]:
    with open(path, "rb") as f:
        return [(i.chunk_start_offset, i.chunk_length) for i in make_reader(f).get_summary().chunk_indexes]


def test_truncated_recording_replays_up_to_the_last_whole_frame(tmp_path):
    write(tmp_path / "r.mcap", [full_frame(k) for k in range(5)])
    data = (tmp_path / "r.mcap").read_bytes()
    chunks = _chunk_offsets(tmp_path / "r.mcap")
    offset, length = chunks[3]
    cut = offset + length // 2  # in the middle of frame 3
    (tmp_path / "cut.mcap").write_bytes(data[:cut])
    reader, frames = read(tmp_path / "cut.mcap")
    assert [f.timestamp for f in frames] == [full_frame(k).timestamp for k in range(3)]
    assert reader.corrupt_frames == 0
    assert f"truncated at byte {offset} of {cut}" in reader.lost
    assert f"({cut - offset} of its {length} bytes)" in reader.lost
    assert "after frame 2" in reader.lost and "at least 1 frame lost" in reader.lost


def test_recording_cut_at_a_frame_boundary_says_the_writer_did_not_finish(tmp_path):
    write(tmp_path / "r.mcap", [full_frame(k) for k in range(3)])
    offset, length = _chunk_offsets(tmp_path / "r.mcap")[1]
    data = (tmp_path / "r.mcap").read_bytes()
    end = offset + length
    while data[end] == 0x07:  # the message index records after the chunk
        end += 9 + struct.unpack_from("<Q", data, end + 1)[0]
    (tmp_path / "cut.mcap").write_bytes(data[:end])
    reader, frames = read(tmp_path / "cut.mcap")
    assert len(frames) == 2 and "without its summary" in reader.lost


def test_unfinished_writer_leaves_a_readable_recording(tmp_path):
    writer = RecordingWriter(tmp_path / "r.mcap", PROFILE)
    for k in range(3):
        writer.write(full_frame(k))
    # the process dies here: no close(), no summary; every written frame is on disk
    reader, frames = read(tmp_path / "r.mcap")
    assert len(frames) == 3 and reader.profile == PROFILE and reader.lost
    writer.close()


def test_a_corrupt_frame_is_skipped_and_counted(tmp_path):
    write(tmp_path / "r.mcap", [full_frame(k) for k in range(4)])
    data = bytearray((tmp_path / "r.mcap").read_bytes())
    offset, length = _chunk_offsets(tmp_path / "r.mcap")[1]
    data[offset + length // 2] ^= 0xFF  # inside frame 1's compressed records
    (tmp_path / "bad.mcap").write_bytes(data)
    reader, frames = read(tmp_path / "bad.mcap")
    assert [f.timestamp for f in frames] == [full_frame(k).timestamp for k in (0, 2, 3)]
    assert reader.corrupt_frames == 1 and reader.lost == ""


def test_damaged_record_length_resumes_from_the_chunk_index(tmp_path):
    write(tmp_path / "r.mcap", [full_frame(k) for k in range(4)])
    data = bytearray((tmp_path / "r.mcap").read_bytes())
    offset, _ = _chunk_offsets(tmp_path / "r.mcap")[1]
    data[offset + 1 : offset + 9] = struct.pack("<Q", 7)  # frame 1's chunk length is now wrong
    (tmp_path / "bad.mcap").write_bytes(data)
    reader, frames = read(tmp_path / "bad.mcap")
    assert len(frames) == 4  # the chunk index has the right length
    assert "resumed" in reader.lost


def test_not_a_recording_is_a_sensor_error(tmp_path):
    (tmp_path / "x.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(SensorError, match="not an MCAP file"):
        RecordingSensor(RecordingSensor.Config(path=str(tmp_path / "x.mcap")))
    from mcap.writer import Writer

    with open(tmp_path / "foreign.mcap", "wb") as f:
        w = Writer(f)
        w.start()
        channel = w.register_channel("/chatter", "json", 0)
        w.add_message(channel, 1, b"{}", 1)
        w.finish()
    with pytest.raises(RecordingError, match="not a navaid recording"):
        RecordingReader(tmp_path / "foreign.mcap")


def test_newer_format_version_is_refused(tmp_path):
    from mcap.writer import Writer

    with open(tmp_path / "future.mcap", "wb") as f:
        w = Writer(f)
        w.start(profile="navaid")
        w.add_metadata("navaid", {"format": "navaid-recording", "format_version": str(FORMAT_VERSION + 1)})
        w.finish()
    with pytest.raises(RecordingError, match="newer"):
        RecordingReader(tmp_path / "future.mcap")


def test_a_file_written_from_the_format_description_with_corrupt_messages(tmp_path):
    """Written with the bare mcap library following navaid.recording's docstring: frame 0 is
    whole, frame 1's depth PNG is cut short and frame 2 lists a stream it lacks (both are skipped
    and counted), frame 3 has raw float32 depth."""
    import io

    from mcap.writer import Writer
    from PIL import Image

    units = (np.arange(12, dtype=np.uint16).reshape(3, 4) + 1000)
    png = io.BytesIO()
    Image.fromarray(units).save(png, format="PNG")
    intr = {"width": 4, "height": 3, "fx": 2.0, "fy": 2.0, "cx": 1.5, "cy": 1.0, "distortion": []}
    with open(tmp_path / "hand.mcap", "wb") as f:
        w = Writer(f)
        w.start(profile="navaid", library="test")
        w.add_metadata("navaid", {"format": "navaid-recording", "format_version": "1", "streams": "depth"})
        frame_ch = w.register_channel("/frame", "json", 0)
        depth_ch = w.register_channel("/depth", "navaid-depth", 0, {"depth_scale": "0.001", "unit": "m"})
        bodies = [png.getvalue(), png.getvalue()[:40], None, np.full((3, 4), 1.25, "<f4").tobytes()]
        for k, body in enumerate(bodies):
            t = 10.0 + k / 30
            if body is not None:
                w.add_message(depth_ch, round(t * 1e9), body, round(t * 1e9), k)
            encoding = "f32le" if k == 3 else "png16"
            record = {"index": k, "timestamp": t, "receive_time": t, "intrinsics": intr,
                      "streams": {"depth": {"encoding": encoding, "shape": [3, 4]}}}
            w.add_message(frame_ch, round(t * 1e9), json.dumps(record).encode(), round(t * 1e9), k)
            w.flush()
        w.finish()
    reader, frames = read(tmp_path / "hand.mcap")
    assert [f.timestamp for f in frames] == [10.0, 10.0 + 3 / 30]
    np.testing.assert_array_equal(frames[0].depth, units.astype(np.float32) * np.float32(0.001))
    np.testing.assert_array_equal(frames[1].depth, np.full((3, 4), 1.25, np.float32))
    assert reader.corrupt_frames == 2 and reader.lost == ""
    assert reader.streams == ("depth",) and frames[0].color is None


def test_garbage_after_the_frames_is_reported_with_an_estimate(tmp_path):
    write(tmp_path / "r.mcap", [full_frame(k) for k in range(4)])
    data = bytearray((tmp_path / "r.mcap").read_bytes())
    offset, length = _chunk_offsets(tmp_path / "r.mcap")[2]
    data[offset:] = b"\xee" * (len(data) - offset)  # frames 2, 3 and the summary overwritten
    (tmp_path / "bad.mcap").write_bytes(data)
    reader, frames = read(tmp_path / "bad.mcap")
    assert len(frames) == 2
    assert reader.lost.startswith(f"damaged at byte {offset} of {len(data)}")
    assert "after frame 1 (the last whole frame)" in reader.lost and "frame(s) lost" in reader.lost

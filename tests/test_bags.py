"""ROS bag reading: every encoding round-trips through every bag format, every bad input is a clear BagError."""

from __future__ import annotations

import os
import shutil
import tracemalloc
from pathlib import Path

import cv2
import numpy as np
import pytest

from _bagkit import DT, K, KINDS, T0, bag_path, bayer_mosaic, color_frames, gray_frames, truncate_copy, write_image_bag
from ibvsplan.errors import BagError, InputError
from ibvsplan.io.bag_writer import BagWriter, copy_bag_with_plan, read_plan_bag, write_plan_bag
from ibvsplan.io.bags import (
    ImagePair,
    compressed_msg_to_gray,
    decode_image,
    is_bag,
    iter_frames,
    open_bag,
    read_image_pair,
)

BGR = color_frames(3)
GRAY_OF_BGR = [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in BGR]
MONO = gray_frames(3)


def _raw_encodings():
    """encoding -> (frames in that layout, expected gray, max abs error, writer kwargs)."""
    e = {}
    e["mono8"] = (MONO, MONO, 0, {})
    e["8UC1"] = (MONO, MONO, 0, {})
    e["mono16"] = ([m.astype(np.uint16) << 8 for m in MONO], MONO, 0, {})
    e["16UC1"] = ([m.astype(np.uint16) << 4 for m in MONO], MONO, 0, {})  # 12-bit data keeps its contrast
    e["mono16_bigendian"] = ([m.astype(np.uint16) << 8 for m in MONO], MONO, 0, {"bigendian": True, "encoding": "mono16"})
    e["mono8_padded"] = (MONO, MONO, 0, {"pad": 7, "encoding": "mono8"})
    e["rgb8"] = ([f[:, :, ::-1] for f in BGR], GRAY_OF_BGR, 0, {})
    e["bgr8"] = (BGR, GRAY_OF_BGR, 0, {})
    e["8UC3"] = (BGR, GRAY_OF_BGR, 0, {})
    e["rgb8_padded"] = ([f[:, :, ::-1] for f in BGR], GRAY_OF_BGR, 0, {"pad": 3, "encoding": "rgb8"})
    alpha = np.full(BGR[0].shape[:2] + (1,), 200, np.uint8)
    e["rgba8"] = ([np.concatenate([f[:, :, ::-1], alpha], 2) for f in BGR], GRAY_OF_BGR, 0, {})
    e["bgra8"] = ([np.concatenate([f, alpha], 2) for f in BGR], GRAY_OF_BGR, 0, {})
    e["rgb16_bigendian"] = ([f[:, :, ::-1].astype(np.uint16) << 8 for f in BGR], GRAY_OF_BGR, 1,
                            {"bigendian": True, "encoding": "rgb16"})
    for pat in ("rggb", "bggr", "gbrg", "grbg"):
        # demosaicing is approximate: compare with the true gray away from the borders (mean error below)
        e[f"bayer_{pat}8"] = ([bayer_mosaic(f, pat) for f in BGR], GRAY_OF_BGR, None, {})
    e["bayer_rggb16"] = ([bayer_mosaic(f, "rggb").astype(np.uint16) << 8 for f in BGR], GRAY_OF_BGR, None, {})
    yuyv = [cv2.cvtColor(f, cv2.COLOR_BGR2YUV_YUY2) if hasattr(cv2, "COLOR_BGR2YUV_YUY2") else None for f in BGR]
    if yuyv[0] is not None:
        e["yuyv"] = (yuyv, [y[:, :, 0] for y in yuyv], 0, {})
    e["32FC1"] = ([m.astype(np.float32) / 255.0 * 3.0 + 1.0 for m in MONO], None, None, {})
    return e


RAW = _raw_encodings()


@pytest.fixture(scope="module")
def encoding_bags(tmp_path_factory):
    """One bag per format, one topic per encoding, three frames each, plus compressed topics."""
    tmp = tmp_path_factory.mktemp("enc")
    out = {}
    for kind in KINDS:
        p = bag_path(tmp, "enc", kind)
        with BagWriter(p, kind) as w:
            for name, (frames, _exp, _tol, kw) in RAW.items():
                kw = dict(kw)
                enc = kw.pop("encoding", name)
                for i, f in enumerate(frames):
                    w.image(f"/{name}/image_raw", T0 + i * DT, f, enc, **kw)
            for name, ext, fmt, conv in COMPRESSED:
                for i, f in enumerate(BGR):
                    ok, buf = cv2.imencode(ext, conv(f))
                    w.compressed(f"/{name}/image_raw/compressed", T0 + i * DT, buf, fmt)
        out[kind] = p
    return out


# name, extension, format string, frame conversion before encoding
COMPRESSED = [
    ("png", ".png", "png", lambda f: f),
    ("png_gray", ".png", "mono8; png compressed ", lambda f: cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)),
    ("png16", ".png", "16UC1; png compressed ", lambda f: cv2.cvtColor(f, cv2.COLOR_BGR2GRAY).astype(np.uint16) << 8),
    ("png_rgb", ".png", "rgb8; png compressed rgb8", lambda f: f[:, :, ::-1]),  # channels stored as RGB
    ("jpeg", ".jpg", "jpeg", lambda f: f),
    ("jpeg_odd", ".jpg", "rgb8; jpeg compressed bgr8", lambda f: f),
    ("jpeg_noformat", ".jpg", "", lambda f: f),
]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", sorted(RAW))
def test_raw_encoding_round_trip(encoding_bags, kind, name):
    frames, expected, tol, _ = RAW[name]
    pair = read_image_pair(encoding_bags[kind], topic=f"/{name}/image_raw")
    assert pair.image0.dtype == np.uint8 and pair.image0.shape == frames[0].shape[:2]
    assert pair.indices == (0, 2) and pair.stamps_ns == (T0, T0 + 2 * DT)
    if expected is None:  # float: min-max normalised, monotone in the data
        src = frames[0].ravel()
        order = np.argsort(src, kind="stable")
        assert np.all(np.diff(pair.image0.ravel()[order].astype(int)) >= 0)
        assert pair.image0.min() == 0 and pair.image0.max() == 255
    elif tol is None:  # Bayer: demosaicing error, but the right pattern (a wrong one swaps R and B: big error)
        inner = (slice(2, -2), slice(2, -2))
        err = np.abs(pair.image0[inner].astype(int) - expected[0][inner].astype(int))
        assert err.mean() < 6, err.mean()
    else:
        assert np.abs(pair.image0.astype(int) - expected[0]).max() <= tol
        assert np.abs(pair.image1.astype(int) - expected[2]).max() <= tol


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", [c[0] for c in COMPRESSED])
def test_compressed_round_trip(encoding_bags, kind, name):
    pair = read_image_pair(encoding_bags[kind], topic=f"/{name}/image_raw/compressed", goal_index=1)
    err = np.abs(pair.image0.astype(int) - GRAY_OF_BGR[0]).mean()
    assert err < (0.01 if "png" in name else 4.0), err
    assert pair.indices == (0, 1) and pair.encoding.startswith("compressed:")


def test_bayer_wrong_pattern_would_be_detected():
    """The Bayer tolerance is meaningful: decoding with the swapped pattern is far off."""
    from types import SimpleNamespace

    mos = bayer_mosaic(BGR[0], "rggb")
    msg = SimpleNamespace(encoding="bayer_bggr8", is_bigendian=0, height=mos.shape[0], width=mos.shape[1],
                          step=mos.shape[1], data=mos.ravel())
    wrong = decode_image(msg, "sensor_msgs/msg/Image")
    assert np.abs(wrong[2:-2, 2:-2].astype(int) - GRAY_OF_BGR[0][2:-2, 2:-2]).mean() > 10


# ---------------------------------------------------------------- unsupported / undecodable encodings


def _compressed_bag(tmp: Path, payloads, fmt: str, kind="ros1") -> Path:
    p = bag_path(tmp, "c", kind)
    with BagWriter(p, kind) as w:
        for i, data in enumerate(payloads):
            w.compressed("/cam/image/compressed", T0 + i * DT, data, fmt)
    return p


def test_qoi_is_unsupported(tmp_path):
    qoi = b"qoif" + bytes(100)
    with pytest.raises(BagError, match="unsupported encoding.*QOI") as ei:
        read_image_pair(_compressed_bag(tmp_path, [qoi, qoi], "qoi; rgb8"))
    assert ei.value.exit_code == 6


def test_compressed_depth_is_unsupported(tmp_path):
    ok, png = cv2.imencode(".png", (MONO[0].astype(np.uint16) << 8))
    data = bytes(12) + png.tobytes()
    with pytest.raises(BagError, match="unsupported encoding.*compressedDepth"):
        read_image_pair(_compressed_bag(tmp_path, [data, data], "16UC1; compressedDepth"))


def test_undecodable_jpeg(tmp_path):
    ok, jpg = cv2.imencode(".jpg", BGR[0])
    bad = jpg.tobytes()[:40]
    with pytest.raises(BagError, match="undecodable CompressedImage: JPEG"):
        read_image_pair(_compressed_bag(tmp_path, [bad, bad], "jpeg"))


def test_unknown_compressed_payload(tmp_path):
    junk = bytes(range(256))
    with pytest.raises(BagError, match="unsupported encoding"):
        read_image_pair(_compressed_bag(tmp_path, [junk, junk], "theora"))


def test_unknown_raw_encoding(tmp_path):
    p = write_image_bag(bag_path(tmp_path, "u", "ros1"), MONO[:2], "weird42")
    with pytest.raises(BagError, match="unsupported encoding: Image encoding 'weird42'"):
        read_image_pair(p)


def test_truncated_image_data():
    from types import SimpleNamespace

    msg = SimpleNamespace(encoding="rgb8", is_bigendian=0, height=48, width=64, step=192, data=np.zeros(100, np.uint8))
    with pytest.raises(BagError, match="image data truncated"):
        decode_image(msg, "sensor_msgs/msg/Image")


# ---------------------------------------------------------------- calibration


@pytest.mark.parametrize("kind", KINDS)
def test_camera_info_k_and_d(tmp_path, kind):
    D = np.array([-0.1, 0.01, 0.001, -0.002, 0.0])
    p = write_image_bag(bag_path(tmp_path, "ci", kind), MONO, D=D, kind=kind)
    pair = read_image_pair(p)
    assert pair.camera is not None
    np.testing.assert_allclose(pair.camera.K, K)
    np.testing.assert_allclose(pair.camera.dist, D)
    assert pair.camera.image_size == (64, 48)
    assert "camera_info" in pair.camera.source


@pytest.mark.parametrize("kind", KINDS)
def test_uncalibrated_camera_info_is_none(tmp_path, kind):
    p = write_image_bag(bag_path(tmp_path, "unc", kind), MONO, K_=np.zeros((3, 3)), kind=kind)
    pair = read_image_pair(p)
    assert pair.camera is None
    assert any("uncalibrated" in w for w in pair.warnings)


def test_no_camera_info_is_not_an_error(tmp_path):
    pair = read_image_pair(write_image_bag(tmp_path / "n.bag", MONO, camera_info=False))
    assert pair.camera is None and pair.warnings == ()


def test_camera_info_of_the_image_namespace(tmp_path):
    K2 = K.copy()
    K2[0, 0] = K2[1, 1] = 500.0
    p = tmp_path / "two.bag"
    with BagWriter(p) as w:
        for i, f in enumerate(MONO):
            w.image("/left/image_raw", T0 + i * DT, f, "mono8")
            w.camera_info("/left/camera_info", T0 + i * DT, K, (64, 48))
            w.camera_info("/right/camera_info", T0 + i * DT, K2, (64, 48))
    assert read_image_pair(p).camera.K[0, 0] == 300.0


# ---------------------------------------------------------------- frame and topic selection


@pytest.fixture(scope="module")
def ten_frames(tmp_path_factory):
    p = tmp_path_factory.mktemp("sel") / "ten.bag"
    return write_image_bag(p, gray_frames(10, seed=3), camera_info=False), gray_frames(10, seed=3)


@pytest.mark.parametrize(
    "kw, want",
    [
        ({}, (0, 9)),
        ({"initial_index": 2, "goal_index": 7}, (2, 7)),
        ({"initial_index": -3, "goal_index": -1}, (7, 9)),
        ({"initial_index": None, "goal_index": None}, (0, 9)),
        ({"initial_time": 0.3, "goal_time": 0.62}, (3, 6)),
        ({"initial_time": 0.0, "goal_time": 0.849}, (0, 8)),
        ({"goal_time": 0.25}, (0, 2)),  # tie between 2 and 3 -> the earlier
        ({"initial_time": T0 / 1e9 + 0.4}, (4, 9)),  # absolute stamp
        ({"initial_time": 0.5, "goal_index": 1}, (5, 1)),
        ({"frames": "2:6"}, (2, 5)),  # a range: the indices count inside it
        ({"frames": "-4:"}, (6, 9)),
        ({"frames": ":3", "initial_index": 1}, (1, 2)),
        ({"frames": (3, 8), "initial_index": -2, "goal_index": 0}, (6, 3)),
        ({"frames": "1:8", "initial_time": 0.9}, (9, 7)),  # times stay relative to the topic
    ],
)
def test_frame_selection(ten_frames, kw, want):
    p, frames = ten_frames
    pair = read_image_pair(p, **kw)
    assert pair.indices == want
    assert np.array_equal(pair.image0, frames[want[0]]) and np.array_equal(pair.image1, frames[want[1]])
    assert pair.stamps_ns == (T0 + want[0] * DT, T0 + want[1] * DT)
    assert isinstance(pair, ImagePair) and pair.topic == "/cam/image_raw" and pair.n_frames == 10


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"initial_index": 10}, "initial index 10 is out of range: the topic has 10 frames"),
        ({"goal_index": -11}, "goal index -11 is out of range"),
        ({"initial_index": 9}, "initial and goal are the same frame"),
        ({"goal_time": 30.0}, "goal time 30.000 s is outside"),
        ({"initial_time": -1.0}, "negative"),
        ({"frames": "4:5"}, "frame range 4:5 selects 1 of the topic's 10 frames"),
        ({"frames": "8:2"}, "selects 0 of"),
        ({"frames": "2:5", "goal_index": 3}, "goal index 3 is out of range: the frame range 2:5 has 3 frames"),
        ({"frames": "a:b"}, "is not START:STOP"),
    ],
)
def test_bad_selection(ten_frames, kw, match):
    with pytest.raises(BagError, match=match):
        read_image_pair(ten_frames[0], **kw)


def test_a_frame_selection_is_the_same_request_as_its_keywords(ten_frames):
    """read_image_pair(p, FrameSelection(...)) == read_image_pair(p, **fields); the range is parsed once, when the
    selection is made (a malformed one is refused before any bag is opened)."""
    from ibvsplan.io.bags import FrameSelection

    p, _frames = ten_frames
    sel = FrameSelection(frames="1:8", initial_index=-2, goal_time=0.35)
    assert sel.frames == (1, 8) and sel.wants_time and not sel.wants_probe
    a, b = read_image_pair(p, sel), read_image_pair(p, frames="1:8", initial_index=-2, goal_time=0.35)
    assert a.indices == b.indices == (6, 3) and np.array_equal(a.image0, b.image0)
    with pytest.raises(TypeError, match="not both"):
        read_image_pair(p, sel, goal_index=2)
    with pytest.raises(BagError, match="is not START:STOP"):
        FrameSelection(frames="x")
    assert FrameSelection(initial_index=None, goal_index=None) == FrameSelection()


def test_iter_frames_range(ten_frames):
    p, frames = ten_frames
    got = list(iter_frames(p, start=1, stop=-2, step=3))
    assert [f.index for f in got] == [1, 4, 7]
    assert all(np.array_equal(f.image, frames[f.index]) for f in got)
    assert [f.index for f in iter_frames(p, start=-2)] == [8, 9]


def test_raw_and_compressed_of_one_stream_autodetect(tmp_path):
    p = tmp_path / "s.bag"
    with BagWriter(p) as w:
        for i, f in enumerate(MONO):
            w.image("/cam/image_raw", T0 + i * DT, f, "mono8")
            w.compressed("/cam/image_raw/compressed", T0 + i * DT, cv2.imencode(".png", f)[1], "png")
    assert read_image_pair(p).topic == "/cam/image_raw"


def test_several_image_topics_need_topic(tmp_path):
    p = tmp_path / "s.bag"
    with BagWriter(p) as w:
        for i, f in enumerate(MONO):
            w.image("/a/image", T0 + i * DT, f, "mono8")
            w.image("/b/image", T0 + i * DT, f, "mono8")
    with pytest.raises(BagError, match="2 image topics; choose one with --topic") as ei:
        read_image_pair(p)
    assert "/a/image, /b/image" in str(ei.value)
    assert read_image_pair(p, topic="/b/image").topic == "/b/image"


# ---------------------------------------------------------------- bad bags (each one a clear BagError)


@pytest.fixture(scope="module")
def good_bags(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("good")
    return {k: write_image_bag(bag_path(tmp, "g", k), MONO, kind=k) for k in KINDS}


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("frac", [0.02, 0.5, 0.9])
def test_truncated_bag(tmp_path, good_bags, kind, frac):
    p = truncate_copy(good_bags[kind], tmp_path / f"t_{kind}", frac)
    with pytest.raises(BagError, match="corrupt or truncated") as ei:
        read_image_pair(p)
    assert ei.value.exit_code == 6


@pytest.mark.parametrize("suffix", [".bag", ".db3", ".mcap"])
def test_corrupt_bag(tmp_path, suffix):
    p = tmp_path / f"junk{suffix}"
    p.write_bytes(np.random.default_rng(1).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    with pytest.raises(BagError, match="corrupt or truncated"):
        read_image_pair(p)


def test_a_bag_of_another_kind_is_named_from_its_magic_bytes(tmp_path, good_bags):
    """The magic bytes are checked before a bag library reads the file: an MCAP file named .bag says what it is."""
    p = tmp_path / "really_mcap.bag"
    shutil.copy(next(good_bags["mcap"].glob("*.mcap")), p)
    with pytest.raises(BagError, match=r"not a ROS1 bag: it starts with .*it is an MCAP file: name it \*\.mcap"):
        read_image_pair(p)


def test_zero_byte_bag(tmp_path):
    (tmp_path / "z.bag").touch()
    with pytest.raises(BagError, match="empty"):
        read_image_pair(tmp_path / "z.bag")


@pytest.mark.parametrize("kind", KINDS)
def test_empty_bag(tmp_path, kind):
    p = bag_path(tmp_path, "e", kind)
    with BagWriter(p, kind):
        pass
    with pytest.raises(BagError, match="bag is empty"):
        read_image_pair(p)


def test_topic_without_messages(tmp_path):
    p = tmp_path / "nomsg.bag"
    with BagWriter(p) as w:
        w.connection("/cam/image_raw", "sensor_msgs/msg/Image")
    with pytest.raises(BagError, match="has no messages"):
        read_image_pair(p)


def test_missing_topic_lists_image_topics(good_bags):
    with pytest.raises(BagError, match="topic /nope not found") as ei:
        read_image_pair(good_bags["ros1"], topic="/nope")
    assert "image topics in this bag: /cam/image_raw" in str(ei.value)


def test_topic_not_an_image(good_bags):
    with pytest.raises(BagError, match="/cam/camera_info is not an image topic .*CameraInfo"):
        read_image_pair(good_bags["sqlite3"], topic="/cam/camera_info")


def test_no_image_topic(tmp_path):
    p = tmp_path / "s.bag"
    with BagWriter(p) as w:
        w.write_msg("/chatter", T0, w.ts.types["std_msgs/msg/String"](data="hi"))
    with pytest.raises(BagError, match="no sensor_msgs/Image or CompressedImage topic.*chatter"):
        read_image_pair(p)


@pytest.mark.parametrize("kind", KINDS)
def test_one_frame_only(tmp_path, kind):
    p = write_image_bag(bag_path(tmp_path, "one", kind), MONO[:1], kind=kind)
    with pytest.raises(BagError, match="one frame only"):
        read_image_pair(p)


def test_missing_path_is_input_error(tmp_path):
    with pytest.raises(InputError, match="bag not found") as ei:
        read_image_pair(tmp_path / "nope.bag")
    assert ei.value.exit_code == 3


def test_folder_that_is_not_a_bag(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(BagError, match="not a ROS2 bag"):
        read_image_pair(tmp_path / "d")


def test_bag_without_definitions_uses_default_typestore(tmp_path, good_bags):
    """Old ROS2 sqlite3 bags have no type definitions: read them with the Humble typestore."""
    import sqlite3

    src = next(good_bags["sqlite3"].glob("*.db3"))
    p = tmp_path / "old.db3"
    shutil.copy(src, p)
    con = sqlite3.connect(p)
    con.execute("DELETE FROM message_definitions")
    con.execute("UPDATE topics SET type_description_hash = ''")
    con.commit()
    con.close()
    from rosbags.highlevel import AnyReader

    with pytest.raises(Exception, match="no type definitions"):  # the precondition: plain AnyReader fails
        with AnyReader([p]):
            pass
    pair = read_image_pair(p)
    assert np.array_equal(pair.image0, MONO[0])


def test_is_bag(tmp_path, good_bags):
    assert all(is_bag(p) for p in good_bags.values())
    assert is_bag(next(good_bags["mcap"].glob("*.mcap")))
    assert not is_bag(tmp_path / "x.png")


def test_one_is_bag_rule_for_plan_info_and_batch(tmp_path):
    """A folder is a bag only with metadata.yaml; any other folder stands for the bags inside it -- the same
    answer from is_bag, batch's expand_inputs and info's expand, and plan reads a folder of exactly one bag."""
    from ibvsplan.batch import expand_inputs
    from ibvsplan.io.info import expand

    frames = gray_frames(2, size=(32, 24))
    ros2 = write_image_bag(tmp_path / "ros2_mcap", frames, kind="mcap")
    mixed = tmp_path / "mixed"  # a.bag, b.bag, c.db3, d_mcap/: four bags, not one
    mixed.mkdir()
    for name in ("a.bag", "b.bag"):
        write_image_bag(mixed / name, frames)
    os.replace(next(write_image_bag(tmp_path / "s", frames, kind="sqlite3").glob("*.db3")), mixed / "c.db3")
    write_image_bag(mixed / "d_mcap", frames, kind="mcap")
    lone = tmp_path / "killed"  # a recording killed before it wrote metadata.yaml: one .db3 in a folder
    lone.mkdir()
    os.replace(next(write_image_bag(tmp_path / "s2", frames, kind="sqlite3").glob("*.db3")), lone / "killed_0.db3")
    two = tmp_path / "two_db3"
    two.mkdir()
    for i in range(2):
        os.replace(next(write_image_bag(tmp_path / f"s3{i}", frames, kind="sqlite3").glob("*.db3")), two / f"{i}.db3")
    (tmp_path / "dir.bag").mkdir()  # a folder named like a bag file is still a folder
    missing, dir_bag = tmp_path / "missing.bag", tmp_path / "dir.bag"
    # input -> (is it one bag, what batch and info take it for)
    expected = {
        ros2: (True, [ros2]),
        mixed / "a.bag": (True, [mixed / "a.bag"]),
        missing: (True, [missing]),  # a bag that is not found (exit 3), not "not a bag"
        mixed: (False, [mixed / "a.bag", mixed / "b.bag", mixed / "c.db3", mixed / "d_mcap"]),
        lone: (False, [lone / "killed_0.db3"]),
        two: (False, [two / "0.db3", two / "1.db3"]),
        dir_bag: (False, [dir_bag]),  # no bags inside: kept, and reported as "holds no bags"
    }
    for p, (one_bag, taken) in expected.items():
        assert is_bag(p) == one_bag, p
        assert expand_inputs([p]) == [str(x) for x in taken], p
        assert expand([p]) == [str(x) for x in taken], p  # info lists what batch runs
    assert np.array_equal(read_image_pair(lone).image1, frames[1])  # the folder of one bag is that bag
    with pytest.raises(BagError, match=r"holds 4 bags \(a.bag, b.bag, c.db3, d_mcap\)"):
        read_image_pair(mixed)
    with pytest.raises(BagError, match="holds no bags"):
        read_image_pair(dir_bag)


# ---------------------------------------------------------------- lazy streaming


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_memory_does_not_grow_with_bag_size(tmp_path, kind):
    """Peak traced memory while picking the last frames of a 400-frame bag ~ that of a 100-frame bag."""
    size = (160, 120)
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 256, (size[1], size[0]), dtype=np.uint8)
    peaks = {}
    for n in (100, 400):
        p = bag_path(tmp_path, f"big{n}", kind)
        with BagWriter(p, kind) as w:
            for i in range(n):
                w.image("/cam/image_raw", T0 + i * DT, np.roll(frame, i, axis=1), "mono8")
        read_image_pair(p)  # warm-up: type compilation and caches are not per-bag memory
        tracemalloc.start()
        try:
            pair = read_image_pair(p, initial_index=-2, goal_time=(n - 10) / 10)
            _, peaks[n] = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert pair.indices == (n - 2, n - 10)
        assert np.array_equal(pair.image0, np.roll(frame, n - 2, axis=1))
    bag_bytes_400 = 400 * size[0] * size[1]  # 7.7 MB of pixels
    # ROS1 holds one (1 MB) chunk at a time, twice (raw + decompressed buffer): growth <= chunk granularity
    assert peaks[400] < peaks[100] + 1.5 * 2**20, peaks
    assert peaks[400] < 0.4 * bag_bytes_400, peaks


# ---------------------------------------------------------------- real bags (../shared/data)


@pytest.mark.shared_data
@pytest.mark.parametrize("rel", ["franka_eye_in_hand.bag", "franka_eye_in_hand_db3",
                                 "franka_eye_in_hand_db3/franka_eye_in_hand_db3.db3"])
def test_real_generated_franka(shared_data, rel):
    p = shared_data / "generated_bags" / rel
    pair = read_image_pair(p)
    assert pair.topic == "/camera/image_raw" and pair.indices == (0, 7) and pair.image0.shape == (480, 640)
    assert pair.camera is not None and pair.camera.K[0, 0] == pytest.approx(607.593, abs=1e-3)
    comp = read_image_pair(p, topic="/camera/image_raw/compressed")  # original PNG bytes: identical pixels
    assert np.array_equal(comp.image0, pair.image0) and np.array_equal(comp.image1, pair.image1)


@pytest.mark.shared_data
def test_real_generated_mcap(shared_data):
    p = shared_data / "generated_bags" / "rbt_sequence_mcap"
    pair = read_image_pair(p, initial_index=3, goal_time=2.0)
    assert pair.topic == "/camera/color/image_raw/compressed" and pair.n_frames == 25
    assert pair.camera is not None and pair.camera.image_size == (640, 480)
    lone = read_image_pair(p / "rbt_sequence_mcap.mcap", initial_index=3, goal_time=2.0)
    assert lone.indices == pair.indices and np.array_equal(lone.image1, pair.image1)


@pytest.mark.shared_data
def test_real_spot_bags_decode(shared_data):
    """Every topic of the Spot bags: raw decodes, compressed decodes close to raw, QOI/compressedDepth refused."""
    d = shared_data / "ctu_vras_spot_bags"
    raw = {}
    with open_bag(d / "image_transport_codecs" / "raw.bag") as r:
        for c, _t, data in r.messages():
            raw[c.topic] = decode_image(r.deserialize(data, c.msgtype), c.msgtype)
    assert {k: v.shape for k, v in raw.items()} == {
        "/spot/camera/frontleft/image": (480, 640), "/spot/camera/hand_color/image": (480, 640),
        "/spot/camera/hand_mono/image": (171, 224), "/spot/depth/frontleft/image": (240, 424)}
    with open_bag(d / "image_transport_codecs" / "compressed.bag") as r:
        for c, _t, data in r.messages():
            g = compressed_msg_to_gray(r.deserialize(data, c.msgtype))
            ref = raw[c.topic.removesuffix("/compressed")]
            assert g.shape == ref.shape
            assert np.abs(g.astype(int) - ref).mean() < 6.0, c.topic  # JPEG loss
    for rel, match in [("image_transport_codecs/compressedDepth.bag", "compressedDepth"),
                       ("qoi_image_transport/compressed.bag", "QOI")]:
        with open_bag(d / rel) as r:
            for c, _t, data in r.messages():
                with pytest.raises(BagError, match=f"unsupported encoding.*{match}"):
                    decode_image(r.deserialize(data, c.msgtype), c.msgtype)


@pytest.mark.shared_data
def test_real_spot_bag_errors(shared_data, tmp_path):
    d = shared_data / "ctu_vras_spot_bags"
    with pytest.raises(BagError, match="4 image topics; choose one with --topic"):
        read_image_pair(d / "image_transport_codecs" / "raw.bag")
    with pytest.raises(BagError, match="one frame only"):
        read_image_pair(d / "qoi_image_transport" / "raw.bag")
    # the real QOI message twice: the encoding error, not the frame count, is reported
    p = tmp_path / "qoi2.bag"
    with open_bag(d / "qoi_image_transport" / "compressed.bag") as r, BagWriter(p) as w:
        c = r.connections[0]
        conn = w._writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest)
        for c, t, data in r.messages():
            w.write_raw(conn, t, data)
            w.write_raw(conn, t + DT, data)
    with pytest.raises(BagError, match="unsupported encoding.*QOI"):
        read_image_pair(p)


# ---------------------------------------------------------------- plans into bags


def _toy_plan(T=5, m=3, t=True):
    from ibvsplan.types import FOV, Margins, Plan

    tau = np.linspace(0, 1, T)
    p = np.stack([np.stack([10 + 5 * tau + i, 20 + 3 * tau * i], -1) for i in range(m)], 1)
    return Plan(tau=tau, p_px=p, Z_rel=np.ones((T, m)) + tau[:, None], G_0_from_tau=np.tile(np.eye(3), (T, 1, 1)),
                g_0_from_tau=np.zeros((T, 3)), delta_g=np.zeros((T, 3)), algorithm="cmin",
                fov=FOV(0, 63, 0, 47), fov_full=FOV(0, 63, 0, 47), margins=Margins(), ids=tuple(f"p{i}" for i in range(m)),
                image_size=(64, 48), t_s=tau * 2 if t else None, endpoint_residual_px=0.25, warnings=("w1",))


@pytest.mark.parametrize("kind", KINDS)
def test_plan_into_new_bag_and_copy(tmp_path, good_bags, kind):
    plan = _toy_plan()
    out = write_plan_bag(plan, bag_path(tmp_path, "plan", kind), kind=kind, stamp_ns=T0)
    back = read_plan_bag(out)
    np.testing.assert_array_equal(back["p_px"], plan.p_px)
    np.testing.assert_array_equal(back["Z_rel"], plan.Z_rel)
    np.testing.assert_array_equal(back["t_s"], plan.t_s)
    assert back["ids"] == plan.ids and back["algorithm"] == "cmin" and back["stamp_ns"] == T0
    assert back["fov"] == (0, 63, 0, 47) and back["visible"] and back["warnings"] == ("w1",)

    src = good_bags[kind]
    dst = bag_path(tmp_path, "copy", kind)
    copy_bag_with_plan(src, dst, _toy_plan(t=False))
    with open_bag(src) as a, open_bag(dst) as b:
        ma = [(c.topic, t, bytes(d)) for c, t, d in a.messages()]
        mb = [(c.topic, t, bytes(d)) for c, t, d in b.messages() if c.topic not in ("/ibvsplan/plan", "/ibvsplan/trajectory")]
        assert ma == mb
    assert read_plan_bag(dst)["t_s"] is None
    assert np.array_equal(read_image_pair(dst).image1, MONO[-1])  # the copy still reads as an input bag
    with pytest.raises(InputError, match="exists already"):
        copy_bag_with_plan(src, dst, plan)
    with pytest.raises(BagError, match="cannot copy a"):
        copy_bag_with_plan(src, tmp_path / ("x_db3" if kind == "ros1" else "x.bag"), plan)


def test_failed_write_leaves_nothing(tmp_path):
    p = tmp_path / "f.bag"
    with pytest.raises(RuntimeError):
        with BagWriter(p) as w:
            w.image("/a", T0, MONO[0], "mono8")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- CLI options


def test_bag_options_decorator():
    import click
    from click.testing import CliRunner

    from ibvsplan.cli._bag_options import bag_options

    @click.command()
    @bag_options
    def cmd(**kw):
        click.echo(repr(sorted(kw.items())))

    r = CliRunner().invoke(cmd, [])
    assert r.output.strip() == repr(sorted(dict.fromkeys(
        ["frames", "goal_index", "goal_time", "initial_index", "initial_time", "probe_index", "probe_time", "topic"]).items()))
    r = CliRunner().invoke(cmd, ["--topic", "/c", "--initial-index", "-2", "--goal-time", "1.5", "--frames", "2:-1",
                                 "--probe-index", "1", "--probe-time", "0.25"])
    assert "('goal_time', 1.5)" in r.output and "('initial_index', -2)" in r.output and "('topic', '/c')" in r.output
    assert "('frames', (2, -1))" in r.output and "('probe_index', 1)" in r.output and "('probe_time', 0.25)" in r.output


def test_plan_and_estimate_commands_take_a_bag(tmp_path):
    """`ibvsplan estimate BAG` / `plan BAG` with bag options (wiring through pipeline.geometry_from_inputs)."""
    pytest.importorskip("ibvsplan.cli.estimate")
    from click.testing import CliRunner

    from ibvsplan.cli.main import cli
    from ibvsplan.io.yamlio import load_yaml_file
    from ibvsplan.synthetic_images import render_pair

    pair = render_pair("two_plane", "general", size=(320, 240))
    p = tmp_path / "s.bag"
    with BagWriter(p) as w:
        for i, im in enumerate([pair.img0, pair.img0, pair.img1]):
            w.image("/cam/image_raw", T0 + i * DT, im, "mono8")
    out = tmp_path / "g.yaml"
    r = CliRunner().invoke(cli, ["estimate", str(p), "--initial-index", "1", "--goal-time", "0.2", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "stamps_ns" in out.read_text() and str(T0 + DT) in out.read_text()
    assert load_yaml_file(out)["image_size"] == [320, 240]
    r = CliRunner().invoke(cli, ["plan", str(p), "--topic", "/nope", "-o", str(tmp_path / "p.csv")])
    assert r.exit_code == 6 and "topic /nope not found" in r.output and not (tmp_path / "p.csv").exists()


def test_seek_and_stream_selection_agree(tmp_path):
    """ROS1 picks frames from its index times and seeks; ROS2 streams: same frames for the same requests,
    including messages that share a stamp."""
    frames = gray_frames(9, size=(16, 12), seed=5)
    stamps = [T0, T0 + DT, T0 + DT, T0 + 2 * DT, T0 + 5 * DT, T0 + 5 * DT, T0 + 5 * DT, T0 + 6 * DT, T0 + 9 * DT]
    bags = {}
    for kind in KINDS:
        p = bag_path(tmp_path, "dup", kind)
        with BagWriter(p, kind) as w:
            for t, f in zip(stamps, frames):
                w.image("/cam/image_raw", t, f, "mono8")
        bags[kind] = p
    rng = np.random.default_rng(0)
    requests = [dict(initial_index=int(i), goal_index=int(j)) for i, j in rng.integers(-9, 9, (12, 2)) if i % 9 != j % 9]
    requests += [dict(initial_time=float(a), goal_time=float(b)) for a, b in rng.uniform(0, 0.95, (12, 2))]
    requests += [dict(initial_index=2, goal_index=5), dict(initial_index=1, goal_index=6)]
    for req in requests:
        got = {}
        for kind, p in bags.items():
            try:
                pr = read_image_pair(p, **req)
                got[kind] = (pr.indices, pr.stamps_ns, pr.image0.tobytes(), pr.image1.tobytes())
            except BagError as exc:
                got[kind] = str(exc).split("[")[0]
        assert got["ros1"] == got["sqlite3"] == got["mcap"], req
        if not isinstance(got["ros1"], str):
            (i0, i1), _, b0, b1 = got["ros1"]
            assert b0 == frames[i0].tobytes() and b1 == frames[i1].tobytes()


def test_plan_command_takes_a_ros2_bag_folder(tmp_path):
    from click.testing import CliRunner

    from ibvsplan.cli.main import cli
    from ibvsplan.synthetic_images import render_pair

    pair = render_pair("two_plane", "general", size=(320, 240))
    p = tmp_path / "s_db3"
    with BagWriter(p, "sqlite3") as w:
        for i, im in enumerate([pair.img0, pair.img1]):
            w.image("/cam/image_raw", T0 + i * DT, im, "mono8")
    r = CliRunner().invoke(cli, ["plan", str(p), "-o", str(tmp_path / "p.csv")])
    assert r.exit_code == 0, r.output

"""`ibvsplan batch`: one plan per bag, goes on past bad bags, make-like skipping, sharding, exit codes."""

from __future__ import annotations

import csv
import os
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from _bagkit import KINDS, T0, DT, bag_path, gray_frames, touch_older, truncate_copy, write_image_bag
from ibvsplan import batch as B
from ibvsplan.errors import EXIT_BATCH_FAILED, InputError
from ibvsplan.io.bag_writer import BagWriter


def fake_worker(bag, out_dir, input_opts, plan_opts):
    """Stands in for estimate+plan: reads the pair for real, writes tiny outputs atomically."""
    from ibvsplan.io.atomic import write_text_atomic
    from ibvsplan.io.bags import read_image_pair

    from ibvsplan.cli._bag_options import BAG_OPTION_NAMES

    pair = read_image_pair(bag, **{k: input_opts[k] for k in BAG_OPTION_NAMES if input_opts.get(k) is not None})
    csv_path, yaml_path = B.outputs_for(bag, out_dir)
    write_text_atomic(csv_path, f"tau,point,u,v,Z\n0,0,{pair.image0.mean():.3f},0,1\n")
    write_text_atomic(yaml_path, f"indices: {list(pair.indices)}\nplan_opts: {sorted(plan_opts)}\n"
                                 f"batch_options: {B.options_fingerprint(input_opts, plan_opts)}\n")
    return {"inliers": int(pair.image0.shape[1]), "visible": True, "min_clearance_px": 1.5, "endpoint_residual_px": 0.0}


def read_summary(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture()
def bag_set(tmp_path):
    """Good bags of every format plus one of every bad kind."""
    d = tmp_path / "bags"
    d.mkdir()
    frames = gray_frames(3, size=(32, 24))
    good = [write_image_bag(bag_path(d, f"good_{k}", k), frames, kind=k) for k in KINDS]
    bad = {}
    bad["truncated"] = truncate_copy(good[0], d / "truncated", 0.5)
    (d / "zero.bag").touch()
    bad["empty_file"] = d / "zero.bag"
    with BagWriter(d / "empty.bag"):
        pass
    bad["empty_bag"] = d / "empty.bag"
    with BagWriter(d / "chatter.bag") as w:
        w.write_msg("/chatter", T0, w.ts.types["std_msgs/msg/String"](data="x"))
    bad["no_image_topic"] = d / "chatter.bag"
    bad["one_frame"] = write_image_bag(d / "one.bag", frames[:1])
    with BagWriter(d / "qoi.bag") as w:
        for i in range(2):
            w.compressed("/cam/image/qoi", T0 + i * DT, b"qoif" + bytes(64), "qoi; rgb8")
    bad["qoi"] = d / "qoi.bag"
    return good, bad


EXPECTED_ERRORS = {
    "truncated": "corrupt or truncated",
    "empty_file": "bag file is empty",
    "empty_bag": "bag is empty",
    "no_image_topic": "no sensor_msgs/Image",
    "one_frame": "one frame only",
    "qoi": "unsupported encoding",
    "missing": "bag not found",
}


def test_batch_goes_on_past_bad_bags_and_reports_them(tmp_path, bag_set):
    good, bad = bag_set
    missing = tmp_path / "bags" / "missing.bag"
    inputs = [str(p) for p in good + list(bad.values())] + [str(missing)]
    res = B.run_batch(inputs, tmp_path / "out", worker=fake_worker)
    rows = read_summary(res.summary_path)
    assert [r["bag"] for r in rows] == sorted(os.path.normpath(p) for p in inputs)
    assert list(rows[0]) == list(B.SUMMARY_COLUMNS)
    by = {Path(r["bag"]).name: r for r in rows}
    for g in good:
        r = by[g.name]
        assert r["status"] == "ok" and r["error"] == "" and r["inliers"] == "32" and r["visible"] == "true"
        assert all(o.is_file() for o in B.outputs_for(str(g), tmp_path / "out"))
    for kind, p in list(bad.items()) + [("missing", missing)]:
        r = by[p.name]
        assert r["status"] == "error", kind
        assert EXPECTED_ERRORS[kind] in r["error"], (kind, r["error"])
        assert "\n" not in r["error"]
        assert not any(o.exists() for o in B.outputs_for(str(p), tmp_path / "out"))
    assert res.exit_code == EXIT_BATCH_FAILED and res.counts == {"ok": 3, "error": 7, "skipped": 0, "cancelled": 0}


def test_stop_on_error(tmp_path, bag_set):
    good, bad = bag_set
    inputs = [bad["empty_bag"], good[0]]  # sorted: empty.bag runs first
    res = B.run_batch(inputs, tmp_path / "out", keep_going=False, worker=fake_worker)
    st_ = {Path(r["bag"]).name: (r["status"], r.get("error", "")) for r in res.rows}
    assert st_["empty.bag"][0] == "error"
    assert st_[good[0].name][0] == "cancelled" and "not run" in st_[good[0].name][1]


def test_skip_if_newer_and_force(tmp_path, bag_set):
    good, _ = bag_set
    out = tmp_path / "out"
    for g in good:
        touch_older(g, 100)
    res1 = B.run_batch(good, out, worker=fake_worker)
    assert res1.counts["ok"] == 3
    res2 = B.run_batch(good, out, worker=fake_worker)
    assert res2.counts == {"ok": 0, "error": 0, "skipped": 3, "cancelled": 0} and res2.exit_code == 0
    rows = read_summary(res2.summary_path)
    assert all(r["status"] == "skipped" and r["inliers"] == "32" for r in rows)  # metrics carried over
    # a bag changed after its outputs -> redone (for a ROS2 folder: a file inside changed)
    future = time.time() + 50
    changed = good[1]
    for f in [changed] + (list(changed.iterdir()) if changed.is_dir() else []):
        os.utime(f, (future, future))
    res3 = B.run_batch(good, out, worker=fake_worker)
    assert {Path(r["bag"]).name: r["status"] for r in res3.rows}[changed.name] == "ok"
    assert res3.counts == {"ok": 1, "error": 0, "skipped": 2, "cancelled": 0}
    # a missing output -> redone
    B.outputs_for(str(good[0]), out)[1].unlink()
    assert B.run_batch(good, out, worker=fake_worker).counts["ok"] == 1 + 1  # good[0] + still-newer good[1]
    assert B.run_batch(good, out, force=True, worker=fake_worker).counts["ok"] == 3


@settings(max_examples=60, deadline=None)
@given(st.lists(st.text(alphabet="abcxyz/._", min_size=1, max_size=6), unique=True, max_size=30), st.integers(1, 7))
def test_shards_partition_the_inputs(names, n):
    shards = [B.shard_inputs(names, (k, n)) for k in range(n)]
    flat = [x for s in shards for x in s]
    assert sorted(flat) == sorted(names)  # every input in exactly one shard
    assert len(flat) == len(set(flat))
    assert all(abs(len(a) - len(b)) <= 1 for a in shards for b in shards)  # balanced
    assert [B.shard_inputs(list(reversed(names)), (k, n)) for k in range(n)] == shards  # independent of order


def test_shard_spec():
    assert B.parse_shard("2/4") == (2, 4)
    for bad in ("4/4", "-1/3", "1", "a/b", "0/0"):
        with pytest.raises(InputError):
            B.parse_shard(bad)
    assert B.summary_name((1, 3)) == "summary-1-of-3.csv"


def test_sharded_runs_cover_everything_without_clobbering(tmp_path, bag_set):
    good, bad = bag_set
    inputs = good + [bad["one_frame"]]
    out = tmp_path / "out"
    seen = []
    for k in range(3):
        res = B.run_batch(inputs, out, shard=f"{k}/3", worker=fake_worker)
        seen += [r["bag"] for r in res.rows]
        assert res.summary_path.name == f"summary-{k}-of-3.csv"
    assert sorted(seen) == sorted(os.path.normpath(str(p)) for p in inputs)
    merged = read_summary(B.merge_summaries(out))
    assert [r["bag"] for r in merged] == sorted(seen)
    assert [r["status"] for r in merged].count("error") == 1


def test_bag_names_and_duplicates(tmp_path):
    assert B.bag_name("runs/a.bag") == "a"
    assert B.bag_name("runs/b_db3/") == "b_db3"
    assert B.bag_name("c.mcap") == "c"
    (tmp_path / "x").mkdir()
    (tmp_path / "y").mkdir()
    with pytest.raises(InputError, match="same outputs run.csv"):
        B.run_batch([tmp_path / "x" / "run.bag", tmp_path / "y" / "run.bag"], tmp_path / "out", worker=fake_worker)


def test_folder_of_bags_expands(tmp_path, bag_set):
    good, bad = bag_set
    got = B.expand_inputs([tmp_path / "bags"])
    assert {Path(g).name for g in got} >= {g.name for g in good} | {"one.bag", "qoi.bag"}
    assert got == sorted(got)


def test_jobs_2_spawn_pool(tmp_path, bag_set):
    good, bad = bag_set
    inputs = good + [bad["qoi"], bad["one_frame"]]
    r1 = B.run_batch(inputs, tmp_path / "o1", worker=fake_worker)
    r2 = B.run_batch(inputs, tmp_path / "o2", jobs=2, worker=fake_worker)
    assert r1.summary_path.read_text() == r2.summary_path.read_text()  # same rows, same order, same bytes
    assert r2.counts == {"ok": 3, "error": 2, "skipped": 0, "cancelled": 0}
    for g in good:
        a, b = (B.outputs_for(str(g), d)[0].read_text() for d in (tmp_path / "o1", tmp_path / "o2"))
        assert a == b


# ---------------------------------------------------------------- CLI


@pytest.fixture()
def cli_fake(monkeypatch):
    monkeypatch.setattr(B, "process_bag", fake_worker)
    from ibvsplan.cli.main import cli

    return lambda args: CliRunner().invoke(cli, ["batch", *map(str, args)])


def test_cli_exit_codes_and_messages(tmp_path, bag_set, cli_fake):
    good, bad = bag_set
    out = tmp_path / "out"
    r = cli_fake([*good, "--out-dir", out, "--samples", "11"])
    assert r.exit_code == 0, r.output
    assert "3 ok, 0 failed, 0 skipped" in r.output
    assert "plan_opts: ['samples']" in B.outputs_for(str(good[0]), out)[1].read_text()
    r = cli_fake([*good, bad["qoi"], "--out-dir", out, "--samples", "11"])
    assert r.exit_code == 1
    assert "failed: " in r.output and "unsupported encoding" in r.output and "0 ok, 1 failed, 3 skipped" in r.output
    # other options: the existing plans are stale (like a Makefile whose recipe changed) and are redone
    r = cli_fake([*good, "--out-dir", out, "--samples", "21"])
    assert r.exit_code == 0 and "3 ok, 0 failed, 0 skipped" in r.output, r.output
    r = cli_fake([*good, bad["qoi"], "--out-dir", out, "-q"])
    assert r.exit_code == 1 and r.output == ""
    r = cli_fake([good[0], "--out-dir", out, "--shard", "3/2"])
    assert r.exit_code == 2 and "shard 3/2 is out of range" in r.output  # a bad option value is a usage error
    r = cli_fake([good[0], "--out-dir", out, "--algorithm", "zzz"])
    assert r.exit_code == 2
    r = cli_fake(["--out-dir", out])
    assert r.exit_code == 2  # no bags


def test_cli_passes_bag_options(tmp_path, bag_set, cli_fake):
    good, _ = bag_set
    out = tmp_path / "out"
    r = cli_fake([good[0], "--out-dir", out, "--initial-index", "1", "--goal-time", "0.2", "--topic", "/cam/image_raw"])
    assert r.exit_code == 0, r.output
    assert "indices: [1, 2]" in B.outputs_for(str(good[0]), out)[1].read_text()


def test_cli_help_has_example():
    from ibvsplan.cli.main import cli

    r = CliRunner().invoke(cli, ["batch", "--help"])
    assert r.exit_code == 0 and "Example" in r.output and "--shard" in r.output and "--initial-time" in r.output


# ---------------------------------------------------------------- the real pipeline (when it is available)


def test_batch_end_to_end_on_a_synthetic_bag(tmp_path):
    """estimate + plan + write_plan per bag, on a rendered 320x240 sequence (skips until the pipeline exists)."""
    pytest.importorskip("ibvsplan.io.plan_file")
    from ibvsplan.errors import IbvsplanError
    from ibvsplan.synthetic_images import render_pair

    pair = render_pair("two_plane", "general", size=(320, 240))
    p = tmp_path / "synth.bag"
    with BagWriter(p) as w:
        for i, im in enumerate([pair.img0, pair.img1]):
            w.image("/cam/image_raw", T0 + i * DT, im, "mono8")
            w.camera_info("/cam/camera_info", T0 + i * DT, pair.K, (320, 240))
    try:
        row = B.process_bag(str(p), str(tmp_path), {}, {"samples": 11}, write_bag=True)
    except IbvsplanError as exc:
        if "not available yet" in str(exc):
            pytest.skip("pipeline.geometry_from_inputs is not implemented yet")
        raise
    csv_path, yaml_path = B.outputs_for(str(p), tmp_path)
    header = csv_path.read_text().splitlines()[0].split(",")
    assert {"tau", "point", "u", "v", "Z"} <= set(header)
    assert yaml_path.is_file() and row["visible"] in (True, False)
    assert np.isfinite(row["min_clearance_px"])
    # the plan also went into a copy of the bag, stamped with the goal frame's time
    from ibvsplan.io.bag_writer import read_plan_bag
    from ibvsplan.io.plan_file import read_plan

    back = read_plan_bag(B.outputs_for(str(p), tmp_path, write_bag=True)[2])
    plan = read_plan(yaml_path)
    np.testing.assert_allclose(back["p_px"], plan.p_px, atol=1e-6)
    assert back["stamp_ns"] == T0 + DT and back["ids"] == plan.ids


def test_batch_write_bag_never_removes_a_folder_of_the_users(tmp_path):
    """`batch --write-bag` replaces its own DIR/N_plan bag on a rerun, but a folder of that name holding the user's
    files is an error row for the bag, the folder untouched and the plan files not written (issue 20: the folder
    was deleted)."""
    from ibvsplan.synthetic_images import render_pair

    pair = render_pair("two_plane", "general", size=(320, 240))
    bag = write_image_bag(tmp_path / "synth", [pair.img0, pair.img1], kind="sqlite3")
    out = tmp_path / "out"
    res = B.run_batch([bag], out, plan_opts={"samples": 11}, write_bag=True)
    assert res.rows[0]["status"] == "ok", res.rows
    csv_path, yaml_path, bag_out = B.outputs_for(str(bag), out, write_bag=True)
    assert bag_out.name == "synth_plan" and (bag_out / "metadata.yaml").is_file()
    res = B.run_batch([bag], out, plan_opts={"samples": 11}, write_bag=True, force=True)  # its own bag: replaced
    assert res.rows[0]["status"] == "ok", res.rows
    (bag_out / "notes.txt").write_text("mine")
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    res = B.run_batch([bag], out, plan_opts={"samples": 11}, write_bag=True, force=True)
    row = res.rows[0]
    assert row["status"] == "error" and "not a bag that ibvsplan wrote (it holds other files: notes.txt)" in row["error"]
    assert (bag_out / "notes.txt").read_text() == "mine"
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name != "summary.csv"} == \
        {k: v for k, v in before.items() if k != "summary.csv"}


@pytest.mark.shared_data
def test_batch_on_real_bags(shared_data, tmp_path):
    """The real pipeline over real bags: the generated ones plan, the odd Spot ones are reported, not fatal."""
    pytest.importorskip("ibvsplan.io.plan_file")
    g = shared_data / "generated_bags"
    spot = shared_data / "ctu_vras_spot_bags"
    inputs = [g / "rbt_sequence_mcap", spot / "qoi_image_transport" / "compressed.bag",
              spot / "image_transport_codecs" / "raw.bag"]
    res = B.run_batch(inputs, tmp_path / "out", plan_opts={"samples": 11})
    by = {r["bag"]: r for r in res.rows}
    assert by[str(inputs[0])]["status"] == "ok", by[str(inputs[0])]
    assert "one frame only" in by[str(inputs[1])]["error"]
    assert "4 image topics" in by[str(inputs[2])]["error"]
    assert res.exit_code == EXIT_BATCH_FAILED
    assert [r["bag"] for r in read_summary(res.summary_path)] == sorted(str(p) for p in inputs)


def test_real_batch_same_results_for_any_jobs(tmp_path):
    """The real pipeline over the project's sample bags: --jobs 2 gives byte-identical outputs to --jobs 1."""
    pytest.importorskip("ibvsplan.io.plan_file")
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_datasets", Path(__file__).parents[1] / "datasets" / "make_datasets.py")
    mk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mk)
    mk.write_all(tmp_path / "ds", 3, (320, 240), force=False)
    r1 = B.run_batch([tmp_path / "ds" / "bags"], tmp_path / "o1", plan_opts={"samples": 11})
    r2 = B.run_batch([tmp_path / "ds" / "bags"], tmp_path / "o2", plan_opts={"samples": 11}, jobs=2)
    assert r1.counts == {"ok": 4, "error": 0, "skipped": 0, "cancelled": 0}, r1.rows  # 3 sample bags + the probe bag (issue 9)
    assert r1.summary_path.read_text() == r2.summary_path.read_text()
    for f in sorted((tmp_path / "o1").glob("*.csv")):
        assert f.read_bytes() == (tmp_path / "o2" / f.name).read_bytes(), f.name


def test_sigterm_cancels_cleanly_with_a_truthful_summary(tmp_path):
    """What Slurm/Kubernetes send on cancel: one error line, exit 143, complete outputs only, a summary
    that marks the rest as cancelled (no glog stack dump from pycolmap, no temp files)."""
    import signal
    import subprocess
    import sys

    from ibvsplan.synthetic_images import render_pair

    pair = render_pair("two_plane", "general", size=(320, 240))
    src = tmp_path / "bags"
    src.mkdir()
    first = write_image_bag(src / "b00.bag", [pair.img0, pair.img1], camera_info=False)  # self-calibration: pycolmap
    for i in range(1, 40):
        (src / f"b{i:02d}.bag").write_bytes(first.read_bytes())
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-c", "from ibvsplan.cli.main import main; main()", "batch", str(src),
                          "--out-dir", str(out)], stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not list(out.glob("*.yaml")) and p.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.02)
    p.send_signal(signal.SIGTERM)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 143, err
    assert err.splitlines() == ["error: terminated (SIGTERM); outputs written so far are complete, nothing is half-written"]
    rows = read_summary(out / "summary.csv")
    assert len(rows) == 40
    ok = [r for r in rows if r["status"] == "ok"]
    cancelled = [r for r in rows if r["status"] == "cancelled"]
    assert ok and cancelled and all(r["error"] == "not run: the batch was cancelled" and r["outputs"] == "none"
                                    for r in cancelled)
    assert {r["status"] for r in rows} <= {"ok", "cancelled"}
    for r in ok:  # every bag reported ok has both outputs, complete
        name = Path(r["bag"]).stem
        assert (out / f"{name}.csv").read_text().startswith("tau,point,id,u,v,Z\n")
    assert not [f for f in out.iterdir() if f.name.startswith(".")]


# ---------------------------------------------------------------- issue 11: nothing good is lost


def killer_worker(bag, out_dir, input_opts, plan_opts):
    """fake_worker, but a pool worker given a bag named *oom* dies of SIGKILL (what the OOM killer sends)."""
    import multiprocessing
    import signal

    if "oom" in Path(bag).name:
        if multiprocessing.parent_process() is None:
            raise InputError("the oom bag reached the calling process (the test expects a pool worker)")
        os.kill(os.getpid(), signal.SIGKILL)
    return fake_worker(bag, out_dir, input_opts, plan_opts)


def test_failed_rerun_keeps_the_earlier_plans(tmp_path, bag_set):
    good, _ = bag_set
    out = tmp_path / "out"
    assert B.run_batch(good, out, worker=fake_worker).counts["ok"] == 3
    before = {o: o.read_bytes() for g in good for o in B.outputs_for(str(g), out)}
    # a typo in an option: every bag fails, and every earlier plan stays
    res = B.run_batch(good, out, worker=fake_worker, input_opts={"goal_index": 99}, force=True)
    assert res.counts["error"] == 3 and res.exit_code == EXIT_BATCH_FAILED
    assert {o: o.read_bytes() for o in before} == before
    for r in read_summary(res.summary_path):
        assert r["status"] == "error" and r["outputs"] == "stale" and "out of range" in r["error"]
        assert r["error"].endswith("the earlier plan was kept")
    # without --force the plans made with other options are stale: the summary says so
    res = B.run_batch(good, out, input_opts={"goal_index": 99})  # the real process_bag: fails reading the bag
    rows = read_summary(res.summary_path)
    assert all(r["outputs"] == "stale" and "made with other options" in r["error"] for r in rows), rows
    assert {o: o.read_bytes() for o in before} == before
    # a bag truncated mid-copy: fails, its plan made from the earlier copy stays
    victim = good[0]
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 2])
    res = B.run_batch([victim], out, worker=fake_worker)
    (row,) = read_summary(res.summary_path)
    assert row["status"] == "error" and "corrupt or truncated" in row["error"]
    assert "made from an older copy of the bag" in row["error"] and row["outputs"] == "stale"
    assert all(o.read_bytes() == before[o] for o in B.outputs_for(str(victim), out))


def test_a_folder_is_a_bag_only_with_metadata_yaml(tmp_path):
    frames = gray_frames(2, size=(32, 24))
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    write_image_bag(mixed / "a.bag", frames)
    write_image_bag(mixed / "b.bag", frames)
    lone = write_image_bag(tmp_path / "lone_sqlite3", frames, kind="sqlite3")
    db3 = next(lone.glob("*.db3"))
    os.replace(db3, mixed / "c.db3")
    ros2 = write_image_bag(mixed / "d_mcap", frames, kind="mcap")
    (mixed / "notes.txt").write_text("not a bag")
    empty = tmp_path / "empty"
    empty.mkdir()
    got = B.expand_inputs([mixed, empty, tmp_path / "missing.bag"])
    assert got == sorted(got)
    assert sorted(Path(g).name for g in got) == ["a.bag", "b.bag", "c.db3", "d_mcap", "empty", "missing.bag"]
    assert B.expand_inputs([ros2]) == [str(ros2)]
    res = B.run_batch([mixed, empty], tmp_path / "out", worker=fake_worker)
    st_ = {Path(r["bag"]).name: r["status"] for r in read_summary(res.summary_path)}
    assert st_ == {"a.bag": "ok", "b.bag": "ok", "c.db3": "ok", "d_mcap": "ok", "empty": "error"}
    assert "not a ROS2 bag" in {Path(r["bag"]).name: r for r in res.rows}["empty"]["error"]


def test_a_dead_worker_marks_its_bag_and_the_batch_goes_on(tmp_path, bag_set):
    good, _ = bag_set
    frames = gray_frames(3, size=(32, 24))
    oom = write_image_bag(tmp_path / "bags" / "a_oom.bag", frames)  # sorted first: handed to a pool worker
    more = [write_image_bag(tmp_path / "bags" / f"m{i}.bag", frames) for i in range(3)]
    inputs = [oom, *good, *more]
    res = B.run_batch(inputs, tmp_path / "out", jobs=3, worker=killer_worker)
    by = {Path(r["bag"]).name: r for r in read_summary(res.summary_path)}
    assert by["a_oom.bag"]["status"] == "error"
    assert by["a_oom.bag"]["error"] == "worker killed: signal 9, probably out of memory"
    assert all(r["status"] == "ok" for n, r in by.items() if n != "a_oom.bag"), by
    assert res.counts == {"ok": 6, "error": 1, "skipped": 0, "cancelled": 0}


def test_garbage_summary_is_ignored_and_rewritten(tmp_path, bag_set):
    good, _ = bag_set
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.csv").write_bytes(b"\x00\xff\xfe not,a,summary\n\x00")
    res = B.run_batch(good[:1], out, worker=fake_worker)
    assert res.counts["ok"] == 1 and len(res.warnings) == 1 and "ignored, it is rewritten" in res.warnings[0]
    assert read_summary(res.summary_path)[0]["status"] == "ok"
    (out / "summary.csv").write_text("bag,status\nx,weird\n")
    res = B.run_batch(good[:1], out, worker=fake_worker)
    assert res.warnings and read_summary(res.summary_path)[0]["status"] == "skipped"


def test_sigterm_with_jobs_2_kills_the_workers_and_writes_the_summary(tmp_path):
    """The process pool is cancelled through public APIs only: exit 143, one line, workers gone, truthful summary."""
    import signal
    import subprocess
    import sys

    from ibvsplan.synthetic_images import render_pair

    pair = render_pair("two_plane", "general", size=(320, 240))
    src = tmp_path / "bags"
    src.mkdir()
    first = write_image_bag(src / "b00.bag", [pair.img0, pair.img1], K_=pair.K)  # the renderer's K: no focal-check warning
    for i in range(1, 16):
        (src / f"b{i:02d}.bag").write_bytes(first.read_bytes())
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "ibvsplan", "batch", str(src), "--out-dir", str(out), "--jobs", "3"],
                         stderr=subprocess.PIPE, text=True)

    def children() -> set[int]:
        kids = set()
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == p.pid:
                        kids.add(int(d.name))
                except (OSError, IndexError, ValueError):
                    pass
        return kids

    t0 = time.monotonic()
    while not list(out.glob("*.yaml")) and p.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.05)
    workers = children()
    p.send_signal(signal.SIGTERM)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 143, err
    assert err.splitlines() == ["error: terminated (SIGTERM); outputs written so far are complete, nothing is half-written"]
    assert workers, "no worker processes were seen"
    t0 = time.monotonic()
    while any(Path(f"/proc/{w}").exists() and "Z" not in Path(f"/proc/{w}/stat").read_text().rsplit(")", 1)[1][:3]
              for w in workers) and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    alive = [w for w in workers if Path(f"/proc/{w}").exists()
             and "Z" not in Path(f"/proc/{w}/stat").read_text().rsplit(")", 1)[1][:3]]
    assert not alive, f"workers still running: {alive}"
    rows = read_summary(out / "summary.csv")
    assert len(rows) == 16 and {r["status"] for r in rows} <= {"ok", "cancelled"}
    assert sum(r["status"] == "ok" for r in rows) >= 1 and any(r["status"] == "cancelled" for r in rows)
    for r in rows:
        if r["status"] == "ok":
            assert (out / f"{Path(r['bag']).stem}.csv").read_text().startswith("tau,point,id,u,v,Z\n")
    assert not [f for f in out.iterdir() if f.name.startswith(".")]


def test_batch_normalized_and_camera_path_match_plan_byte_for_byte(tmp_path):
    """`batch --normalized --camera-path` writes what `plan BAG --normalized --camera-path F` writes, with the
    bag's K (x = K^-1 p against the stored calibration); dropping --normalized redoes the bag, a lost .tum too."""
    import subprocess
    import sys

    from ibvsplan.io.camera_path_file import read_camera_path
    from ibvsplan.synthetic_images import render_pair

    pair = render_pair("two_plane", "general", size=(320, 240))
    src = tmp_path / "bags"
    src.mkdir()
    bag = write_image_bag(src / "r.bag", [pair.img0, pair.img1], K_=pair.K)
    cli = [sys.executable, "-m", "ibvsplan"]
    opts = ["--duration", "4", "--samples", "21"]
    out = tmp_path / "out"
    r = subprocess.run(cli + ["batch", str(src), "-o", str(out), *opts, "--normalized", "--camera-path", "-q"],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(cli + ["plan", str(bag), *opts, "--normalized", "--camera-path", str(tmp_path / "p.tum"),
                              "-o", str(tmp_path / "p.csv")], capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    assert (out / "r.csv").read_bytes() == (tmp_path / "p.csv").read_bytes()
    assert (out / "r.tum").read_bytes() == (tmp_path / "p.tum").read_bytes()
    rows = list(csv.DictReader((out / "r.csv").open()))
    p = np.array([[float(w["u"]), float(w["v"]), 1.0] for w in rows])
    x = np.array([[float(w["x"]), float(w["y"]), 1.0] for w in rows])
    np.testing.assert_allclose(x, p @ np.linalg.inv(pair.K).T, atol=1e-6)  # the bag's K, no distortion
    t_s = read_camera_path(out / "r.tum")[0]
    assert t_s[0] == 0 and t_s[-1] == pytest.approx(4.0)

    def statuses(*extra):
        subprocess.run(cli + ["batch", str(src), "-o", str(out), *opts, *extra, "-q"], check=True, timeout=180)
        return [row["status"] for row in read_summary(out / "summary.csv")]

    assert statuses("--normalized", "--camera-path") == ["skipped"]
    assert statuses("--camera-path") == ["ok"]  # other options: redone
    assert "x" not in (out / "r.csv").read_text().splitlines()[0].split(",")
    (out / "r.tum").unlink()
    assert statuses("--camera-path") == ["ok"] and (out / "r.tum").is_file()

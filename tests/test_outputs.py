"""The one plan -> files flow (ibvsplan.outputs.plan_outputs) and the output set under it (ibvsplan.io.atomic)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from ibvsplan.errors import InputError
from ibvsplan.io.atomic import OutputSet
from ibvsplan.options import PlanRequest
from ibvsplan.outputs import PlanRecord, output_set, plan_outputs
from ibvsplan.synthetic import paper_replica


@pytest.fixture(scope="module")
def geom():
    return paper_replica().geometry(zeta=1.0)


def _files(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): (p.read_bytes() if p.is_file() else b"<dir>") for p in sorted(d.rglob("*"))}


def test_output_set_stages_everything_and_renames_in_the_order_added(tmp_path, monkeypatch):
    """Nothing is replaced before the commit; the renames run in the order the targets were added; a folder
    replaces a folder (the old one moved aside first); no temporary is left."""
    (tmp_path / "a.txt").write_text("old a")
    (tmp_path / "tree").mkdir()
    (tmp_path / "tree" / "old.txt").write_text("old tree")
    outs = OutputSet()
    outs.add(tmp_path / "a.txt", "-o")
    outs.add(tmp_path / "tree", "--tree", tree=True, guard=lambda p: None)
    outs.add(tmp_path / "b.txt", "--b")
    renamed: list[Path] = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda s, d: (real(s, d), renamed.append(Path(d))))
    with outs:
        outs.put_text(tmp_path / "a.txt", "new a")
        outs.put_written(tmp_path / "tree", lambda tmp: (tmp.mkdir(), (tmp / "new.txt").write_text("new tree")))
        outs.put_bytes(tmp_path / "b.txt", b"new b")
        assert (tmp_path / "a.txt").read_text() == "old a" and not (tmp_path / "b.txt").exists()
        outs.commit()
    assert [d.name for d in renamed if d.parent == tmp_path] == ["a.txt", "tree", "b.txt"]  # (the old tree: aside)
    assert _files(tmp_path) == {"a.txt": b"new a", "b.txt": b"new b", "tree": b"<dir>", "tree/new.txt": b"new tree"}


def test_a_failure_before_the_commit_changes_no_target(tmp_path):
    (tmp_path / "a.txt").write_text("old a")
    outs = OutputSet()
    outs.add(tmp_path / "a.txt")
    outs.add(tmp_path / "bag", "--write-bag", tree=True)
    before = _files(tmp_path)
    with pytest.raises(InputError, match=r"the writer failed \[.*/bag\]"), outs:
        outs.put_text(tmp_path / "a.txt", "new a")

        def failing(tmp: Path) -> None:
            tmp.mkdir()
            raise InputError("the writer failed", where=str(tmp))  # the message names the target, not the temporary

        outs.put_written(tmp_path / "bag", failing)
        outs.commit()
    assert _files(tmp_path) == before


def test_add_checks_before_any_work(tmp_path):
    outs = OutputSet()
    outs.add(tmp_path / "a.csv")
    with pytest.raises(InputError, match="--camera-path names the same file as another output"):
        outs.add(tmp_path / "." / "a.csv", "--camera-path")
    with pytest.raises(InputError, match="output directory .* does not exist"):
        outs.add(tmp_path / "no" / "a.csv")
    (tmp_path / "d").mkdir()
    with pytest.raises(InputError, match="--x: output path is a directory"):
        outs.add(tmp_path / "d", "--x")
    with pytest.raises(InputError, match="output exists already"):
        outs.add(tmp_path / "d", "--bag", tree=True)  # no guard: an existing tree is refused
    with pytest.raises(InputError, match="names an existing folder"):
        outs.add(tmp_path / "d" / "..", "--bag", tree=True, guard=lambda p: None)
    assert len(outs) == 1 and _files(tmp_path) == {"d": b"<dir>"}


def test_a_device_target_is_written_at_the_commit_before_any_rename(tmp_path):
    """/dev/full as one output: the commit fails on it before renaming the others (the earlier file stays)."""
    (tmp_path / "a.txt").write_text("old a")
    outs = OutputSet()
    outs.add(tmp_path / "a.txt")
    outs.add("/dev/full", "--camera-path")
    with pytest.raises(InputError, match="No space left"), outs:
        outs.put_text(tmp_path / "a.txt", "new a")
        outs.put_text("/dev/full", "x" * 10000)
        outs.commit()
    assert _files(tmp_path) == {"a.txt": b"old a"}


def test_plan_outputs_writes_what_it_says_in_the_order_it_says(geom, tmp_path):
    req = PlanRequest(samples=11, duration=2.0, normalized=True, output=str(tmp_path / "p.csv"),
                      camera_path=str(tmp_path / "p.tum"), write_bag=str(tmp_path / "p.bag"))
    res = plan_outputs(geom, req, also=(str(tmp_path / "p.yaml"),),
                       record=PlanRecord(info={"batch_options": "abc"}, warnings=("from the estimate",)))
    assert res.written == tuple(str(tmp_path / n) for n in ("p.csv", "p.tum", "p.bag", "p.yaml"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.bag", "p.csv", "p.tum", "p.yaml"]
    np.testing.assert_allclose(res.K, geom.K)
    assert res.planned.xy_n is not None and res.plan.p_ddot_px is not None  # normalised; accelerations for the bag
    assert res.plan.warnings[0] == "from the estimate" and res.plan.info["batch_options"] == "abc"
    from ibvsplan.io.plan_file import read_plan

    back = read_plan(tmp_path / "p.yaml")
    assert back.info["batch_options"] == "abc" and back.T == 11


def test_plan_outputs_fails_before_the_work_and_touches_nothing(geom, tmp_path):
    """A missing K (--camera-path) and an existing bag are refused before the planning, every output as it was."""
    (tmp_path / "p.csv").write_text("old")
    no_K = paper_replica().geometry(zeta=1.0)
    import dataclasses

    no_K = dataclasses.replace(no_K, camera=None)
    with pytest.raises(InputError, match="--camera-path needs the camera intrinsics K"):
        plan_outputs(no_K, PlanRequest(output=str(tmp_path / "p.csv"), camera_path=str(tmp_path / "p.tum")))
    (tmp_path / "b").mkdir()
    with pytest.raises(InputError, match="the bag exists already"):
        output_set(PlanRequest(output=str(tmp_path / "p.csv"), write_bag=str(tmp_path / "b")))
    assert _files(tmp_path) == {"b": b"<dir>", "p.csv": b"old"}

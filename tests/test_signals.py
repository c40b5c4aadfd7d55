"""SIGTERM / Ctrl-C in the CLI process (ibvsplan._signals, ibvsplan.batch): a cancelled batch always writes
its summary, a signal is never raised inside pycolmap's import, and one that a library swallowed still
cancels the batch.

Each case runs in a child process with the CLI's handlers installed (not pytest's), and delivers the
signal at a chosen point of the code (no timing): what a scheduler's SIGTERM does when it lands there.
"""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

# a child's prelude: three (empty) bags and a worker writing complete outputs with known metrics
PRELUDE = """
import os, signal, sys, time
from pathlib import Path
from ibvsplan import _signals, batch
from ibvsplan.batch import outputs_for, run_batch

_signals.install()
src = Path("bags")
src.mkdir()
for n in "abc":
    (src / f"{n}.bag").write_bytes(b"")

def write_outputs(bag, out_dir):
    csv_path, yaml_path = outputs_for(bag, out_dir)
    csv_path.write_text("tau,point,id,u,v,Z\\n0,0,0,1.0,2.0,1.0\\n")
    yaml_path.write_text("format: ibvsplan-plan\\nvisible: true\\nmin_clearance_px: 3.5\\n"
                         "endpoint_residual_px: 0.0\\ninfo:\\n  batch_inliers: 42\\n")
    return {"inliers": 42, "visible": True, "min_clearance_px": 3.5, "endpoint_residual_px": 0.0}

def sigterm_and_wait():
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(30)  # the handler raises Terminated at once (this sleep is interrupted)
    print("the signal did not arrive")

def main(**kw):
    try:
        res = run_batch([src], "out", **kw)
        print("returned", res.counts)
    except _signals.Terminated:
        print("terminated")
"""


def run_child(code: str, tmp_path: Path) -> subprocess.CompletedProcess:
    script = tmp_path / "child.py"
    script.write_text(textwrap.dedent(PRELUDE) + textwrap.dedent(code))
    return subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120, cwd=tmp_path)


def summary(tmp_path: Path) -> dict[str, dict[str, str]]:
    path = tmp_path / "out" / "summary.csv"
    assert path.is_file(), "no summary.csv"
    with open(path, newline="") as f:
        return {Path(r["bag"]).name: r for r in csv.DictReader(f)}


def test_sigterm_inside_a_library_import_still_writes_the_summary(tmp_path):
    """The flaky `batch --jobs 3` SIGTERM test, made deterministic.  The calling process runs bags too;
    the SIGTERM lands while its bag imports PyYAML for the first time (half-way: yaml.error is registered,
    the package is not), after another bag's outputs were complete.  The summary must report that bag ok
    with its metrics, read back from its YAML plan, which imports PyYAML again: a half-imported library
    must not cost the summary ("partially initialized module 'yaml' has no attribute 'error'")."""
    r = run_child("""
        import importlib.abc

        armed, fired = [False], []

        class SigtermInsideYamlImport(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if armed[0] and name == "yaml.representer" and not fired:
                    fired.append(name)
                    os.kill(os.getpid(), signal.SIGTERM)
                return None

        sys.meta_path.insert(0, SigtermInsideYamlImport())

        def worker(bag, out_dir, input_opts, plan_opts):
            out = write_outputs(bag, out_dir)  # complete, but the row is never taken
            armed[0] = True
            import yaml  # noqa: F401 - the caller's first write of a YAML plan imports it
            sigterm_and_wait()  # PyYAML was imported already (no import to land in): the signal comes here
            return out

        main(worker=worker)
        """, tmp_path)
    assert r.stdout.strip() == "terminated", (r.stdout, r.stderr)
    rows = summary(tmp_path)
    assert rows["a.bag"]["status"] == "ok" and rows["a.bag"]["outputs"] == "new", rows
    assert rows["a.bag"]["error"] == "completed during cancellation"
    assert (rows["a.bag"]["inliers"], rows["a.bag"]["visible"], rows["a.bag"]["min_clearance_px"]) == \
        ("42", "true", "3.500000")
    for n in ("b.bag", "c.bag"):
        assert rows[n]["status"] == "cancelled" and rows[n]["outputs"] == "none", rows[n]
        assert rows[n]["error"] == "not run: the batch was cancelled"
    assert not [f for f in (tmp_path / "out").iterdir() if f.name.startswith(".")]


def test_a_second_signal_while_the_summary_is_written_waits_for_it(tmp_path):
    """Slurm's SIGTERM and then a Ctrl-C (or a second SIGTERM): the second one lands inside the summary's
    writing; it is raised once the summary is on disk, not instead of it."""
    r = run_child("""
        format_summary = batch.format_summary

        def second_signal_inside(rows):
            os.kill(os.getpid(), signal.SIGINT)
            text = format_summary(rows)  # (the handler runs at the first call in here)
            print("written on")
            return text

        batch.format_summary = second_signal_inside

        def worker(bag, out_dir, input_opts, plan_opts):
            if bag.endswith("b.bag"):
                sigterm_and_wait()
            return write_outputs(bag, out_dir)

        try:
            main(worker=worker)
        except KeyboardInterrupt:
            print("interrupted after the summary")
        """, tmp_path)
    assert r.stdout.split("\n")[:2] == ["written on", "interrupted after the summary"], (r.stdout, r.stderr)
    rows = summary(tmp_path)
    assert [rows[n]["status"] for n in ("a.bag", "b.bag", "c.bag")] == ["ok", "cancelled", "cancelled"], rows


def test_a_signal_that_a_library_swallowed_still_cancels_the_batch(tmp_path):
    """pybind11 turns an exception raised inside a module's import into ImportError, pycolmap that into
    RuntimeError ("Cannot import the C++ backend"): the batch's `except Exception` would report the bag
    failed and go on.  The SIGTERM must still cancel the batch."""
    r = run_child("""
        def worker(bag, out_dir, input_opts, plan_opts):
            if bag.endswith("a.bag"):
                try:
                    sigterm_and_wait()
                except BaseException as exc:
                    raise RuntimeError("Cannot import the C++ backend pycolmap._core") from exc
            return write_outputs(bag, out_dir)

        main(worker=worker)
        """, tmp_path)
    assert r.stdout.strip() == "terminated", (r.stdout, r.stderr)
    rows = summary(tmp_path)
    assert {n: rows[n]["status"] for n in rows} == {"a.bag": "cancelled", "b.bag": "cancelled", "c.bag": "cancelled"}
    assert all(rows[n]["error"] == "not run: the batch was cancelled" for n in rows)


def test_sigterm_during_pycolmaps_import_is_raised_after_it(tmp_path):
    """A SIGTERM that another thread (OpenBLAS's) takes while the main thread imports pycolmap (SIGTERM
    blocked there) runs our handler in the main thread inside the import: it must be held until pycolmap
    is imported, which would otherwise stay broken for the process."""
    pytest.importorskip("pycolmap")
    r = run_child("""
        import _thread, importlib.abc
        import numpy  # noqa: F401 - OpenBLAS's thread exists, as in the real pipeline

        fired = []

        class SigtermBeforeCore(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name == "pycolmap._core" and not fired:
                    fired.append(name)
                    _thread.interrupt_main(signal.SIGTERM)  # as if delivered to another thread, now
                return None

        sys.meta_path.insert(0, SigtermBeforeCore())
        try:
            _signals.import_pycolmap()
            print("not terminated")
        except _signals.Terminated:
            print("terminated")
        import pycolmap
        print("usable", callable(pycolmap.Camera))
        """, tmp_path)
    assert r.stdout.split("\n")[:2] == ["terminated", "usable True"], (r.stdout, r.stderr)


def test_after_install_no_thread_can_take_sigterm_and_it_still_arrives(tmp_path):
    """glog (installed by pycolmap's import) kills the process with a stack dump when any thread takes a
    SIGTERM while its handler is in place; OpenBLAS's and OpenCV's threads used to be able to.  After
    install() every thread of the CLI process blocks SIGTERM (read from /proc: the kernel's own record), a
    forwarder hands it to the main thread, and the handler runs there even when the signal lands just
    before a blocking call (the sleep below)."""
    if not Path("/proc/self/task").is_dir():
        pytest.skip("needs /proc")
    r = run_child("""
        import threading
        import numpy as np, cv2
        cv2.setNumThreads(2)
        cv2.GaussianBlur(np.zeros((512, 512), np.float32), (5, 5), 1.0)  # OpenCV's pool starts at its first call
        from ibvsplan._signals import import_pycolmap
        import_pycolmap()
        open_to_sigterm = []
        for task in Path("/proc/self/task").iterdir():
            if int(task.name) == getattr(getattr(_signals, "_forwarder", None), "native_id", -1):
                continue  # it waits for SIGTERM in sigwait (the kernel unblocks it for the wait): no handler runs
            status = (task / "status").read_text()
            blocked = int(status.split("SigBlk:")[1].split()[0], 16)
            if not blocked & (1 << (signal.SIGTERM - 1)):
                open_to_sigterm.append(status.split("Name:")[1].split()[0])
        print("threads", len(list(Path("/proc/self/task").iterdir())), "open", open_to_sigterm)
        def kill_soon():
            time.sleep(0.2)
            os.kill(os.getpid(), signal.SIGTERM)
        threading.Thread(target=kill_soon).start()
        t0 = time.monotonic()
        try:
            time.sleep(30)
            print("not interrupted")
        except _signals.Terminated:
            print("terminated", "late" if time.monotonic() - t0 > 5 else "at once")
        """, tmp_path)
    lines = r.stdout.splitlines()
    assert lines[0].startswith("threads ") and int(lines[0].split()[1]) >= 3, r.stdout  # numpy/OpenCV started some
    assert lines[0].endswith("open []"), r.stdout
    assert lines[1] == "terminated at once", (r.stdout, r.stderr)
    assert "Aborted" not in r.stderr, r.stderr


# --- Ctrl-C at any moment of `plan IMG IMG` is exit 130 (issue 20: exit 5 at 0.4 s, killed by the signal) ----

# the child: SIGINT as in an interactive shell (a background job inherits it ignored), then "ready" once the
# interpreter runs our code (its own start-up, before any code of ours, is not ours to handle), then the
# console script's entry point
CLI_CHILD = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
print("ready", flush=True)
{before}
sys.argv = ["ibvsplan", *sys.argv[1:]]
from ibvsplan._entry import main
{call}
"""


def _cli_child(tmp_path: Path, args: list[str], before: str = "", call: str = "main()") -> subprocess.Popen:
    script = tmp_path / "cli_child.py"
    script.write_text(CLI_CHILD.format(before=textwrap.dedent(before), call=textwrap.dedent(call)))
    p = subprocess.Popen([sys.executable, str(script), *args], cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    return p


@pytest.fixture(scope="module")
def image_pair(tmp_path_factory):
    import cv2

    from ibvsplan.synthetic_images import render_pair

    d = tmp_path_factory.mktemp("pair")
    pair = render_pair("two_plane", "general", size=(320, 240))
    cv2.imwrite(str(d / "a.png"), pair.img0)
    cv2.imwrite(str(d / "b.png"), pair.img1)
    return d


def _check_outcome(rc: int, err: str, out: Path, label: str) -> str:
    """130 with one 'interrupted' line (an output, if any, complete), or 0 with the complete output."""
    assert rc in (0, 130), (rc, err)
    if rc == 130:
        assert err.splitlines()[-1] in ("error: interrupted", f"error: {label}: interrupted"), err
        assert len([ln for ln in err.splitlines() if ln.startswith("error")]) == 1, err
    else:
        assert out.is_file() and "error" not in err, err
    if out.is_file():  # atomic: never half-written
        rows = out.read_text().splitlines()
        assert rows[0].startswith("tau,point,id,u,v,Z") and len(rows) == 1 + 101 * 12, len(rows)
        out.unlink()
    return "130" if rc == 130 else "done"


def test_sigint_at_random_moments_of_plan_is_always_130(image_pair, tmp_path):
    """~20 delays over the whole run of `plan a.png b.png` (imports, features, estimation, planning, writing,
    exit): every outcome is 130 with one line, or (the signal landed after the work) 0 with the plan."""
    import random
    import shutil
    import time

    for n in ("a.png", "b.png"):
        shutil.copy(image_pair / n, tmp_path / n)
    args = ["plan", "a.png", "b.png", "-o", "o.csv"]
    t0 = time.monotonic()
    p = _cli_child(tmp_path, args)
    _, err = p.communicate(timeout=120)
    full = time.monotonic() - t0
    assert p.returncode == 0, err
    (tmp_path / "o.csv").unlink()
    rng = random.Random(20)
    outcomes = []
    for delay in sorted(rng.uniform(0.0, 1.1 * full) for _ in range(20)):
        p = _cli_child(tmp_path, args)
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        outcomes.append(_check_outcome(p.returncode, err, tmp_path / "o.csv", "plan[a.png b.png]"))
    assert "130" in outcomes  # the delays reached into the run


def test_sigint_as_the_process_exits_never_kills_it_by_the_signal(image_pair, tmp_path):
    """A Ctrl-C right after our entry point returned (in the console script's frame, then the interpreter's
    shutdown, which puts the default handler back) ended the process by the signal (-2)."""
    import shutil

    shutil.copy(image_pair / "a.png", tmp_path / "a.png")
    shutil.copy(image_pair / "b.png", tmp_path / "b.png")
    p = _cli_child(tmp_path, ["plan", "a.png", "b.png", "-o", "o.csv"], before="import os, time",
                   call="""
                   try:
                       main()
                   finally:
                       os.kill(os.getpid(), signal.SIGINT)
                       time.sleep(0.5)
                   """)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, (p.returncode, err)  # the work was done before the signal: it is ignored
    assert (tmp_path / "o.csv").is_file()


def test_an_interrupt_a_library_turned_into_an_estimation_error_is_130(image_pair, tmp_path):
    """A library that turns the KeyboardInterrupt into its own error (pybind11: ImportError / RuntimeError),
    which the estimation then reports as too few inliers: exit 5 at 0.4 s in the field; it must be 130."""
    import shutil

    shutil.copy(image_pair / "a.png", tmp_path / "a.png")
    shutil.copy(image_pair / "b.png", tmp_path / "b.png")
    p = _cli_child(tmp_path, ["plan", "a.png", "b.png", "-o", "o.csv"], before="""
        import os, time
        from ibvsplan.errors import EstimationError
        from ibvsplan.estimation import selection

        real = selection.select

        def swallowing(*a, **k):
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(30)
            except KeyboardInterrupt:
                raise EstimationError("too few inliers (a library made its own error of the Ctrl-C)") from None
            return real(*a, **k)

        selection.select = swallowing
        """)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, (p.returncode, err)
    assert err.splitlines()[-1] == "error: plan[a.png b.png]: interrupted", err
    assert not (tmp_path / "o.csv").exists()


# a real bag through the real per-bag flow; the SIGTERM lands at a chosen point of writing its outputs
PAIR_CHILD = """
import os, signal, sys, time
from pathlib import Path
sys.path.insert(0, {tests!r})
from ibvsplan import _signals

_signals.install()
from _bagkit import write_image_bag
from ibvsplan.batch import run_batch
from ibvsplan.io import plan_file
from ibvsplan.synthetic_images import render_pair

pair = render_pair("two_plane", "general", size=(320, 240))
Path("bags").mkdir()
write_image_bag(Path("bags") / "a.bag", [pair.img0, pair.img1], K_=pair.K)
run_batch(["bags"], "out", plan_opts={{"samples": 5}}, camera_path=True)  # the earlier outputs, complete

fired = []

def sigterm_here():
    if fired:
        return
    fired.append(1)
    before = _signals.delivered()
    os.kill(os.getpid(), signal.SIGTERM)
    t0 = time.monotonic()
    while _signals.delivered() == before and time.monotonic() - t0 < 30:  # until our handler has run
        time.sleep(0.001)

if sys.argv[1] == "yaml_text":  # the YAML plan's text is being made: the CSV and the TUM file are done
    real_yaml = plan_file.plan_to_yaml

    def plan_to_yaml(*a, **k):
        sigterm_here()
        return real_yaml(*a, **k)

    plan_file.plan_to_yaml = plan_to_yaml
else:  # the CSV has just been renamed into place
    real_replace = os.replace

    def replace(src, dst, *a, **k):
        real_replace(src, dst, *a, **k)
        if str(dst).endswith("a.csv"):
            sigterm_here()

    os.replace = replace
try:
    run_batch(["bags"], "out", plan_opts={{"samples": 11}}, camera_path=True)
    print("returned")
except _signals.Terminated:
    print("terminated")
"""


@pytest.mark.parametrize("point", ["yaml_text", "csv_renamed"])
def test_a_cancelled_bag_leaves_its_outputs_all_new_or_all_old(tmp_path, point):
    """`batch` cancelled by SIGTERM while it writes a bag's outputs (issue 20: in 2 of 14 trials a fresh CSV
    without its YAML): the CSV, the YAML and the TUM file are either all the earlier run's (5 samples) or all the
    new one's (11), and the summary says which; no temporary is left.  The signal lands while the YAML's text is
    made (the CSV and the TUM file were written before it) and just after the CSV's rename."""
    script = tmp_path / "child.py"
    script.write_text(PAIR_CHILD.format(tests=str(Path(__file__).parent)))
    r = subprocess.run([sys.executable, str(script), point], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.stdout.strip() == "terminated", (r.stdout, r.stderr)
    out = tmp_path / "out"
    from ibvsplan.io.plan_file import read_plan_metadata

    csv_samples = len({ln.split(",")[0] for ln in (out / "a.csv").read_text().splitlines()[1:]})
    tum_samples = len([ln for ln in (out / "a.tum").read_text().splitlines() if not ln.startswith("#")])
    samples = {csv_samples, tum_samples, read_plan_metadata(out / "a.yaml")["samples"]}
    assert samples in ({5}, {11}), samples
    row = summary(tmp_path)["a.bag"]
    if samples == {11}:
        assert (row["status"], row["outputs"], row["error"]) == ("ok", "new", "completed during cancellation"), row
    else:
        assert (row["status"], row["outputs"]) == ("cancelled", "stale"), row
    assert not [f for f in out.iterdir() if f.name.startswith(".")]
    assert samples == ({5} if point == "yaml_text" else {11})  # before the renames: old; once they began: new

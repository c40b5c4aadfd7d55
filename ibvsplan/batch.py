"""Many bags -> one plan per bag, plus ``summary.csv`` (the engine behind ``ibvsplan batch``).

Per bag ``B`` (name ``N`` = the file or folder name without ``.bag``/``.db3``/``.mcap``):

* work: ``ibvsplan.pipeline.geometry_from_inputs([B], *options_from_kwargs(input_opts))`` ->
  ``ibvsplan.outputs.plan_outputs`` (the planner, then ``DIR/N.csv`` and ``DIR/N.yaml``: all new or all old,
  the one flow of ``ibvsplan plan``);
* optionally (``write_bag``) a copy of the bag with the plan added on ``/ibvsplan/plan``
  (``DIR/N.plan.bag`` or ``DIR/N_plan/``; message type in :mod:`ibvsplan.io.bag_writer`);
* skipped like make when all outputs exist, are newer than the bag (for a ROS2
  bag folder: than every file in it) and were made with the same options; ``force=True``
  redoes it;
* a failing bag writes nothing and **keeps** the outputs of an earlier run (a rerun with a
  typo in an option, or a bag truncated mid-copy, must not destroy good plans): its row
  says why it failed and ``outputs`` = ``stale``; the batch goes on (``keep_going=False``
  stops at the first failure; the bags not run then are ``cancelled``).

Inputs: a bag file (``.bag``, ``.db3``, ``.mcap``) or a ROS2 bag folder (a folder with
``metadata.yaml``); any other folder stands for the bag files and bag folders directly
inside it.  Every input named appears in the summary (a path that is not a bag, or a folder
without bags, as an error).

``DIR/summary.csv`` (``DIR/summary-K-of-N.csv`` for shard K/N, so array jobs
never overwrite each other's summary) has one row per bag, sorted by the bag path,
columns :data:`SUMMARY_COLUMNS`; ``status`` is ``ok``, ``error``, ``skipped`` or
``cancelled`` (not run: the batch was cancelled, or stopped after a failure); ``outputs``
is ``new`` (written by this run), ``current`` (skipped: up to date), ``stale`` (an earlier
run's outputs, made with other options or from an older bag, were kept) or ``none``.
Metrics of a skipped bag come from its YAML plan (or the previous summary).

Sharding ``K/N`` (0 <= K < N): inputs are sorted by path and input ``i`` belongs to
shard ``i % N == K``, so N independent jobs (Slurm array, Kubernetes indexed job,
``make -j``) partition any input list without a scheduler of ours.

``jobs > 1`` runs ``jobs - 1`` workers of a ``concurrent.futures.ProcessPoolExecutor``
(*spawn*) plus the calling process: every worker imports the heavy libraries itself (the
caller has them already, so it starts at once) and runs single-threaded OpenCV/BLAS (no
oversubscription).  A worker that dies (the OOM killer's SIGKILL, a crash in C code) marks
its bag ``error`` ("worker killed: signal 9, probably out of memory"), the pool is rebuilt
and the batch goes on; the other bags that were in flight are run again.

This module imports only the standard library at import time.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from .errors import EXIT_BATCH_FAILED, EXIT_OK, IbvsplanError, InputError
from .io.atomic import ensure_dir

__all__ = [
    "SUMMARY_COLUMNS",
    "BatchResult",
    "bag_name",
    "expand_inputs",
    "parse_shard",
    "shard_inputs",
    "outputs_for",
    "is_up_to_date",
    "summary_name",
    "run_batch",
    "process_bag",
    "merge_summaries",
]

SUMMARY_COLUMNS = ("bag", "status", "inliers", "visible", "min_clearance_px", "endpoint_residual_px", "error", "outputs")
STATUSES = ("ok", "error", "skipped", "cancelled")
_METRICS = ("inliers", "visible", "min_clearance_px", "endpoint_residual_px")


@dataclass
class BatchResult:
    rows: list[dict[str, Any]]
    summary_path: Path
    counts: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        """0 when no bag failed (ok or skipped), 1 (EXIT_BATCH_FAILED) otherwise."""
        return EXIT_BATCH_FAILED if self.counts.get("error", 0) else EXIT_OK


# ---------------------------------------------------------------------------------------------
# inputs


def bag_name(path: "str | os.PathLike[str]") -> str:
    """Output base name of a bag: ``runs/a.bag`` -> ``a``, ``b_db3/`` -> ``b_db3``, ``c.mcap`` -> ``c``."""
    from .io.bags import BAG_SUFFIXES  # not at import time: numpy's threads must start after _signals.install()

    p = Path(os.path.normpath(str(path)))
    return p.stem if p.suffix in BAG_SUFFIXES else p.name


def expand_inputs(inputs: Iterable["str | os.PathLike[str]"]) -> list[str]:
    """The bags to process, sorted, without duplicates.

    A folder that is not itself a bag stands for the bags directly inside it
    (:func:`ibvsplan.io.bags.bags_in`).  Paths that do not exist, files that are not bags and folders
    without bags are kept (each is reported as an error in the summary, never silently dropped).
    """
    from .io.bags import bags_in, is_bag

    out: set[str] = set()
    for x in inputs:
        p = Path(x)
        if p.is_dir() and not is_bag(p):
            found = bags_in(p)
            if not found:
                out.add(os.path.normpath(str(p)))  # reported as "not a bag" by the worker
            out.update(os.path.normpath(str(c)) for c in found)
        else:
            out.add(os.path.normpath(str(p)))
    return sorted(out)


def parse_shard(spec: "str | tuple[int, int] | None") -> tuple[int, int] | None:
    """``"K/N"`` -> (K, N) with 0 <= K < N; None stays None."""
    if spec is None:
        return None
    if isinstance(spec, tuple):
        k, n = spec
    else:
        try:
            ks, ns = str(spec).split("/")
            k, n = int(ks), int(ns)
        except ValueError:
            raise InputError(f"shard {spec!r} is not K/N", hint="e.g. --shard 0/4 (shards 0..3 of 4)") from None
    if n < 1 or not 0 <= k < n:
        raise InputError(f"shard {k}/{n} is out of range", hint=f"K must be 0..N-1 (N = {n})")
    return int(k), int(n)


def shard_inputs(inputs: Sequence[str], shard: tuple[int, int] | None) -> list[str]:
    """Inputs of shard (K, N): sorted inputs ``i`` with ``i % N == K``."""
    s = sorted(inputs)
    if shard is None:
        return s
    k, n = shard
    return [x for i, x in enumerate(s) if i % n == k]


def outputs_for(bag: str, out_dir: "str | os.PathLike[str]", write_bag: bool = False,
                camera_path: bool = False) -> tuple[Path, ...]:
    """``(DIR/N.csv, DIR/N.yaml)``, plus the plan bag ``DIR/N.plan.bag`` (ROS1) or ``DIR/N_plan/``
    (ROS2, same storage as the input) when ``write_bag``, plus the camera path ``DIR/N.tum`` (TUM format)
    when ``camera_path``."""
    name = bag_name(bag)
    d = Path(out_dir)
    outs: tuple[Path, ...] = (d / f"{name}.csv", d / f"{name}.yaml")
    if write_bag:
        outs += (d / (f"{name}.plan.bag" if Path(bag).suffix == ".bag" else f"{name}_plan"),)
    if camera_path:
        outs += (d / f"{name}.tum",)
    return outs


def _bag_mtime(bag: Path) -> float:
    if bag.is_dir():
        times = [f.stat().st_mtime for f in bag.iterdir() if f.is_file()]
        return max(times, default=bag.stat().st_mtime)
    return bag.stat().st_mtime


def is_up_to_date(bag: str, outputs: Sequence[Path]) -> bool:
    """True when every output exists and is at least as new as the bag (make's rule)."""
    b = Path(bag)
    try:
        t_bag = _bag_mtime(b)
        return all(o.exists() and _bag_mtime(o) >= t_bag for o in outputs)
    except OSError:
        return False


def options_fingerprint(input_opts: dict, plan_opts: dict, normalized: bool = False) -> str:
    """A short stable digest of the options that shape a plan (stored in each YAML plan's ``info``)."""
    import hashlib
    import json

    keep = {k: v for k, v in {**input_opts, **plan_opts}.items() if v is not None}
    if normalized:  # only when set: the fingerprints of plans made without it do not change
        keep["normalized"] = True
    text = json.dumps(keep, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def has_fingerprint(outputs: Sequence[Path], fingerprint: str) -> bool:
    """True when the YAML plan among ``outputs`` was made with the options of ``fingerprint``."""
    ys = [o for o in outputs if o.suffix == ".yaml"]
    try:
        return all(f"batch_options: {fingerprint}" in y.read_text(encoding="utf-8", errors="replace") for y in ys)
    except OSError:
        return False


def summary_name(shard: tuple[int, int] | None) -> str:
    return "summary.csv" if shard is None else f"summary-{shard[0]}-of-{shard[1]}.csv"


# ---------------------------------------------------------------------------------------------
# per-bag work (runs in the worker process)


def process_bag(bag: str, out_dir: str, input_opts: dict, plan_opts: dict, write_bag: bool = False,
                normalized: bool = False, camera_path: bool = False) -> dict[str, Any]:
    """Plan for one bag and write ``DIR/N.csv`` and ``DIR/N.yaml``; returns the metrics of a summary row.

    ``normalized``: the plan also in normalised coordinates x, y (as ``ibvsplan plan --normalized``);
    ``camera_path``: also ``DIR/N.tum``, the planned camera poses (as ``ibvsplan plan --camera-path``).
    Both need a K (a CameraInfo, ``--camera``/``--focal`` or the self-calibration): UsageError otherwise.

    ``write_bag``: also a copy of the bag with the plan on ``/ibvsplan/plan`` (ImagePointPlan) and
    ``/ibvsplan/trajectory`` (trajectory_msgs/msg/JointTrajectory)
    (``ibvsplan.io.bag_writer.copy_bag_with_plan``), stamped with the goal frame's time.

    Raises IbvsplanError subclasses on failure.
    """
    from .io.bags import is_bag
    from .options import PlanRequest, options_from_kwargs
    from .outputs import PlanRecord, output_set, plan_outputs
    from .pipeline import geometry_from_inputs

    if not Path(bag).exists():
        raise InputError("bag not found", where=bag, hint="check the path")
    try:  # OpenCV's RANSAC (USAC) draws from a process-global RNG: re-seed so that a bag's
        import cv2  # result does not depend on which bags the same process planned before (or --jobs)

        cv2.setRNGSeed(0)
    except Exception:  # noqa: BLE001
        pass
    if not is_bag(bag):
        if Path(bag).is_dir():
            raise InputError("folder is not a ROS2 bag (no metadata.yaml) and holds no bags", where=bag,
                             hint="give bag files (.bag, .db3, .mcap), ROS2 bag folders, or folders of them "
                                  "(sub-folders of sub-folders are not searched: name them)")
        raise InputError("not a bag (ROS1 .bag, ROS2 folder, .db3 or .mcap)", where=bag)
    outs = outputs_for(bag, out_dir, write_bag, camera_path)
    request = PlanRequest(**plan_opts, normalized=normalized, output=str(outs[0]),
                          camera_path=str(outs[-1]) if camera_path else None,
                          write_bag=str(outs[2]) if write_bag else None, force=True)  # its own outputs
    output_set(request, also=(str(outs[1]),))  # checked before the work (a folder of the user's is never replaced)
    # input_opts: the CLI's option names (EstimationOptions/FrameSelection.as_kwargs(): the options fingerprint is
    # over them); parsed here into the bundles
    geometry, report = geometry_from_inputs([bag], *options_from_kwargs(input_opts))
    # the estimation's warnings travel with the plan (`ibvsplan plan` prints them), and the options fingerprint lets
    # a later batch with other options redo this bag instead of skipping it; the YAML plan that holds it is written
    # last (outputs.plan_outputs: `also`)
    record = PlanRecord(info={"batch_options": options_fingerprint(input_opts, plan_opts, normalized),
                              "batch_inliers": report.inliers}, warnings=tuple(report.warnings))
    p = plan_outputs(geometry, request, report=report, also=(str(outs[1]),), bag_copy_of=bag if write_bag else None,
                     record=record).plan
    return {
        "inliers": report.inliers,
        "visible": bool(p.visible),
        "min_clearance_px": float(p.min_clearance_px),
        "endpoint_residual_px": float(p.endpoint_residual_px),
        "warnings": list(p.warnings),
    }


_STARTED: Any = None  # worker side: queue telling the parent which bag this process runs


def _init_worker(threads: int | None = 1, started: Any = None) -> None:
    import signal

    from ._signals import quiet_exit_on_sigterm

    global _STARTED
    _STARTED = started
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the parent reports it
    quiet_exit_on_sigterm()
    # a SIGTERM blocked by the parent when this worker was spawned stays blocked (the mask survives
    # exec): unblock it here, so a pending SIGTERM now ends this worker quietly
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
    if threads is None:
        return
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)
    try:  # pragma: no cover - depends on the worker importing cv2 at all
        import cv2

        cv2.setNumThreads(threads)
    except Exception:  # noqa: BLE001
        pass


def _run_task(task: tuple) -> dict[str, Any]:
    """Top-level (picklable) task runner: never raises for a bad bag; returns a summary row.

    A failed bag writes nothing and removes nothing: outputs of an earlier run stay in place.
    """
    bag, out_dir, input_opts, plan_opts, worker, outputs = task
    row: dict[str, Any] = {"bag": bag, "status": "ok"}
    fn = worker or process_bag
    # the optional outputs are passed only when asked for: a custom worker need not know them
    kwargs = {k: True for k, v in outputs.items() if v}
    try:
        row.update(fn(bag, out_dir, input_opts, plan_opts, **kwargs) or {})
    except IbvsplanError as exc:
        row.update(status="error", error=exc.one_line())
    except MemoryError:
        row.update(status="error", error="out of memory (try fewer --samples, or a smaller --max-pixels)")
    except Exception as exc:  # noqa: BLE001 - one bad bag must not stop the batch
        row.update(status="error", error=f"internal error {exc.__class__.__name__}: {' '.join(str(exc).split())}")
    return row


def _run_task_here(task: tuple) -> dict[str, Any]:
    """:func:`_run_task` in the calling process: a SIGTERM / Ctrl-C that a library swallowed on its way
    (turned into its own error, which :func:`_run_task` would report as the bag's failure) cancels the batch."""
    from ._signals import reraise_swallowed

    with reraise_swallowed():
        return _run_task(task)


def _run_task_in_worker(task: tuple) -> dict[str, Any]:
    """:func:`_run_task` in a pool worker, first telling the parent which process runs the bag (so that a
    worker killed by the OOM killer is blamed on its own bag, not on the others in flight)."""
    if _STARTED is not None:
        _STARTED.put((task[0], os.getpid()))
    return _run_task(task)


# ---------------------------------------------------------------------------------------------
# summary


def _fmt(v: Any) -> str:
    if v is None or v == "":
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{round(v, 6) + 0.0:.6f}"  # + 0.0: no "-0.000000" for a point exactly on the border
    return " ".join(str(v).split())


def format_summary(rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SUMMARY_COLUMNS)
    for r in sorted(rows, key=lambda r: r["bag"]):
        w.writerow([_fmt(r.get(c, "")) for c in SUMMARY_COLUMNS])
    return buf.getvalue()


def _read_summary_checked(path: "str | os.PathLike[str]") -> tuple[dict[str, dict[str, str]], str | None]:
    """(rows keyed by bag, None), or ({}, why) when the file exists but is not a summary written by ibvsplan."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            if not reader.fieldnames or not {"bag", "status"} <= set(reader.fieldnames):
                return {}, "it has no bag,status header"
            rows = {}
            for r in reader:
                if not isinstance(r.get("bag"), str) or r.get("status") not in STATUSES:
                    return {}, f"line {reader.line_num} is not a summary row"
                rows[r["bag"]] = {k: (v if isinstance(v, str) else "") for k, v in r.items() if isinstance(k, str)}
            return rows, None
    except FileNotFoundError:
        return {}, None
    except (OSError, csv.Error, UnicodeDecodeError, ValueError, TypeError) as exc:
        return {}, " ".join(f"{exc.__class__.__name__}: {exc}".split())[:120]


def read_summary(path: "str | os.PathLike[str]") -> dict[str, dict[str, str]]:
    """Rows of an existing summary keyed by bag ({} when absent, unreadable or not a summary)."""
    return _read_summary_checked(path)[0]


def merge_summaries(out_dir: "str | os.PathLike[str]", dest: "str | os.PathLike[str] | None" = None) -> Path:
    """Merge ``DIR/summary-K-of-N.csv`` of sharded runs into ``DIR/summary.csv`` (or ``dest``), sorted by bag."""
    from .io.atomic import write_text_atomic

    d = Path(out_dir)
    rows: dict[str, dict[str, Any]] = {}
    for f in sorted(d.glob("summary-*-of-*.csv")):
        rows.update(read_summary(f))
    target = Path(dest) if dest is not None else d / "summary.csv"
    write_text_atomic(target, format_summary(list(rows.values())))
    return target


def plan_metrics(yaml_path: "str | os.PathLike[str]") -> dict[str, Any]:
    """The summary metrics recorded in a YAML plan written by a batch ({} when it is not one)."""
    from .io.plan_file import read_plan_metadata

    meta = read_plan_metadata(yaml_path)
    if meta is None:
        return {}
    info = meta.get("info") if isinstance(meta.get("info"), dict) else {}
    out: dict[str, Any] = {k: meta[k] for k in ("visible", "min_clearance_px", "endpoint_residual_px") if k in meta}
    if isinstance(info.get("batch_inliers"), int):
        out["inliers"] = info["batch_inliers"]
    return out


# ---------------------------------------------------------------------------------------------
# the process pool


class _TrackedContext:
    """A multiprocessing context that keeps the worker ``Process`` objects it creates.

    ``ProcessPoolExecutor(mp_context=...)`` creates its workers through the context, so this gives
    the exit code of a dead worker (``Process.exitcode``: -9 for the OOM killer's SIGKILL) and lets a
    cancelled batch kill its workers, through public APIs only.
    """

    def __init__(self, base: Any):
        self._base = base
        self.processes: list[Any] = []

    def Process(self, *args: Any, **kwargs: Any) -> Any:  # noqa: N802 - the context API's name
        proc = self._base.Process(*args, **kwargs)
        self.processes.append(proc)
        return proc

    def __getattr__(self, name: str) -> Any:
        return getattr(self._base, name)


def _death_reason(exitcode: "int | None") -> str:
    """Summary text for a worker that died while planning a bag."""
    import signal

    if exitcode is None:
        return "worker died (exit status unknown)"
    if exitcode < 0:
        sig = -exitcode
        if sig == signal.SIGKILL:
            return f"worker killed: signal {sig}, probably out of memory"
        try:
            name = signal.Signals(sig).name
        except ValueError:
            name = "unknown signal"
        return f"worker killed: signal {sig} ({name})"
    return f"worker exited with code {exitcode}"


def _run_parallel(tasks: list[tuple], jobs: int, take: Callable[[dict[str, Any]], bool], threads: int | None = 1) -> None:
    """Run ``tasks`` on ``jobs - 1`` spawned workers (a ProcessPoolExecutor) plus the calling process.

    The caller has its libraries imported already, so it starts at once, while each spawned
    worker first pays its own imports (~1.4 s for cv2 + pycolmap + scipy); the caller runs a task
    whenever every worker is busy.  ``take(row)`` returning False stops handing out tasks (the
    running ones finish and are reported).

    A dead worker breaks the pool: its bag gets an error row (:func:`_death_reason`), the bags that
    had not started go back to the queue, and a pool is built anew.  When the dead worker's bag cannot
    be told (it died before reporting), the bags in flight are run again one at a time: one that
    breaks the pool alone is the culprit.  Cancellation (SIGTERM, Ctrl-C) kills the workers.
    """
    import multiprocessing as mp
    import signal
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    from ._signals import held

    ctx = _TrackedContext(mp.get_context("spawn"))
    started = mp.get_context("spawn").SimpleQueue()
    n_workers = min(jobs, len(tasks)) - 1
    pending: deque = deque(tasks)
    suspects: deque = deque()  # tasks in flight when a worker died unattributed: rerun alone
    inflight: dict[Any, tuple] = {}
    pid_of: dict[str, int] = {}
    isolated: list[Any] = []  # the future of a suspect running alone
    unblamed, serial = [0], [False]
    stop = False

    def new_pool() -> ProcessPoolExecutor:
        ctx.processes.clear()
        return ProcessPoolExecutor(n_workers, mp_context=ctx, initializer=_init_worker, initargs=(threads, started))

    def drain_started() -> None:
        while not started.empty():
            bag, pid = started.get()
            pid_of[bag] = pid

    def record(row: dict[str, Any]) -> None:
        nonlocal stop
        if not take(row):
            stop = True

    def rebuild(broken: list[tuple[Any, tuple]]) -> None:
        """The pool broke: blame the dead worker's bag, requeue the others, start a new pool."""
        nonlocal pool
        wait(list(inflight))  # the executor fails every future of a broken pool
        broken += [(f, inflight.pop(f)) for f in list(inflight)]
        pool.shutdown(wait=True)
        drain_started()
        # workers stopped by the executor after the break exit 143 (our quiet SIGTERM) or -15
        dead = {p.pid: p.exitcode for p in ctx.processes if p.exitcode not in (None, 0, 143, -signal.SIGTERM)}
        alone = bool(isolated) and len(broken) == 1 and broken[0][0] is isolated[0]
        isolated.clear()
        blamed = False
        for _f, t in sorted(broken, key=lambda ft: ft[1][0], reverse=True):
            pid = pid_of.pop(t[0], None)
            if alone or (pid is not None and pid in dead):
                code = dead.get(pid) if pid is not None else None
                if code is None and len(dead) == 1:
                    code = next(iter(dead.values()))
                record({"bag": t[0], "status": "error", "error": _death_reason(code)})
                blamed = True
            elif pid is None or dead:
                pending.appendleft(t)  # never started, or a bystander of another bag's death
            else:
                suspects.append(t)  # started, but no worker can be blamed: run it alone
        unblamed[0] = 0 if blamed else unblamed[0] + 1
        if unblamed[0] >= 3:  # workers die without running a bag (e.g. at start-up): go on without a pool
            serial[0] = True
            pending.extendleft(reversed(suspects))
            suspects.clear()
        pool = new_pool()

    pool = new_pool()
    cancelled = False
    restore = _limit_threads_here() if threads is not None else (lambda: None)
    try:
        while True:
            drain_started()
            broken: list[tuple[Any, tuple]] = []
            for f in [f for f in inflight if f.done()]:
                t = inflight.pop(f)
                try:
                    row = f.result()
                except BrokenProcessPool:
                    broken.append((f, t))
                    continue
                except Exception as exc:  # noqa: BLE001 - e.g. a result that cannot be unpickled
                    row = {"bag": t[0], "status": "error", "error": f"internal error {exc.__class__.__name__}: {exc}"}
                if isolated and f is isolated[0]:
                    isolated.clear()
                pid_of.pop(t[0], None)
                record(row)
            if broken:
                rebuild(broken)
                continue
            if stop:
                for f in list(inflight):
                    if f.cancel():
                        inflight.pop(f)
                if not inflight:
                    break
                wait(list(inflight), return_when=FIRST_COMPLETED)
                continue
            # hand out work: a suspect runs alone in the pool
            while len(inflight) < n_workers and not isolated and not serial[0]:
                if suspects:
                    if inflight:
                        break
                    t = suspects.popleft()
                    f = pool.submit(_run_task_in_worker, t)
                    isolated.append(f)
                elif pending:
                    t = pending.popleft()
                    f = pool.submit(_run_task_in_worker, t)
                else:
                    break
                inflight[f] = t
            if pending and not suspects:
                record(_run_task_here(pending.popleft()))  # the caller works too
                continue
            if not inflight and not pending and not suspects:
                break
            wait(list(inflight), timeout=1.0, return_when=FIRST_COMPLETED)
    except BaseException:
        cancelled = True  # SIGTERM / Ctrl-C (or a bug)
        raise
    finally:
        restore()
        if cancelled:
            with held():  # a second SIGTERM / Ctrl-C must not leave workers running (none of this waits)
                for proc in ctx.processes:  # our own Process objects (public API): no private pool attributes
                    with contextlib.suppress(Exception):
                        proc.kill()
                pool.shutdown(wait=False, cancel_futures=True)
        else:
            pool.shutdown(wait=True)  # workers exit normally (SIGTERM makes pycolmap's glog print a stack trace)
        with contextlib.suppress(Exception):
            started.close()


def _limit_threads_here() -> Callable[[], None]:
    """Single-threaded OpenCV in the calling process while it shares the cores with workers; returns a restore."""
    try:
        import cv2

        n = cv2.getNumThreads()
        cv2.setNumThreads(1)
        return lambda: cv2.setNumThreads(n)
    except Exception:  # noqa: BLE001
        return lambda: None


# ---------------------------------------------------------------------------------------------
# driver


def _import_summary_readers() -> None:
    """Import what :func:`plan_metrics` imports on its first call (see its use in :func:`run_batch`)."""
    import yaml  # noqa: F401 - imported by ibvsplan.io.yamlio's functions when first called

    from .io import plan_file, yamlio  # noqa: F401


def _kept_note(bag: str, outs: Sequence[Path], fingerprint: str, custom_worker: bool) -> str:
    """What an unsuccessful bag left in place: '' (nothing) or a note for the summary's error column."""
    if not any(o.exists() for o in outs):
        return ""
    if not all(o.exists() for o in outs):
        return "the earlier outputs that exist were kept (some are missing)"
    if not custom_worker and not has_fingerprint(outs, fingerprint):
        return "the earlier plan (made with other options) was kept"
    if not is_up_to_date(bag, outs):
        return "the earlier plan (made from an older copy of the bag) was kept"
    return "the earlier plan was kept"


def run_batch(
    inputs: Iterable["str | os.PathLike[str]"],
    out_dir: "str | os.PathLike[str]",
    *,
    jobs: int = 1,
    keep_going: bool = True,
    force: bool = False,
    shard: "str | tuple[int, int] | None" = None,
    input_opts: dict | None = None,
    plan_opts: dict | None = None,
    on_result: Callable[[dict[str, Any]], None] | None = None,
    worker: Callable[..., dict] | None = None,
    write_bag: bool = False,
    threads_per_job: int | None = 1,
    normalized: bool = False,
    camera_path: bool = False,
) -> BatchResult:
    """Run the batch; see the module doc.  ``on_result`` is called once per bag (progress).

    ``threads_per_job``: OpenCV/BLAS threads per process when ``jobs > 1`` (None = library defaults).
    ``write_bag``, ``normalized``, ``camera_path``: the optional outputs of :func:`process_bag`.
    ``worker`` replaces :func:`process_bag` (must be a picklable top-level function when
    ``jobs > 1``).  Raises InputError for a bad shard spec, an out-dir that cannot be
    created, a summary path that is a folder, or two bags with the same output name.
    An existing summary that is not one written by ibvsplan is ignored and rewritten
    (``BatchResult.warnings`` says so).
    """
    shard_t = parse_shard(shard)
    bags = shard_inputs(expand_inputs(inputs), shard_t)
    names: dict[str, str] = {}
    for b in bags:
        n = bag_name(b)
        if n in names:
            raise InputError(
                f"two bags would write the same outputs {n}.csv: {names[n]} and {b}",
                hint="rename one, or run them into different --out-dir",
            )
        names[n] = b
    out = ensure_dir(out_dir)
    summary_path = out / summary_name(shard_t)
    if summary_path.is_dir():
        raise InputError("the summary path is a folder", where=str(summary_path), hint="remove or rename it")
    previous, why = _read_summary_checked(summary_path)
    warnings: list[str] = []
    if why is not None:
        warnings.append(f"{summary_path} is not a summary written by ibvsplan ({why}): ignored, it is rewritten")
    input_opts = dict(input_opts or {})
    plan_opts = dict(plan_opts or {})
    custom_worker = worker not in (None, process_bag)

    rows: list[dict[str, Any]] = []
    todo: list[str] = []
    fingerprint = options_fingerprint(input_opts, plan_opts, normalized)

    def current(b: str) -> bool:
        outs = outputs_for(b, out, write_bag, camera_path)
        return is_up_to_date(b, outs) and (custom_worker or has_fingerprint(outs, fingerprint))

    def with_metrics(row: dict[str, Any], b: str) -> dict[str, Any]:
        """Fill empty metrics from the bag's YAML plan, else from the previous summary's ok/skipped row."""
        try:
            have = plan_metrics(outputs_for(b, out, write_bag, camera_path)[1])
        except Exception:  # noqa: BLE001 - metrics are best effort: a row (and the summary) is not
            have = {}
        old = previous.get(b)
        if old and old.get("status") in ("ok", "skipped"):
            have = {**{c: old.get(c, "") for c in _METRICS}, **have}
        for c in _METRICS:
            if row.get(c, "") in ("", None) and have.get(c, "") not in ("", None):
                row[c] = have[c]
        return row

    for b in bags:
        if not force and current(b):
            row = with_metrics({"bag": b, "status": "skipped", "outputs": "current"}, b)
            rows.append(row)
            if on_result:
                on_result(row)
        else:
            todo.append(b)

    outputs = {"write_bag": write_bag, "normalized": normalized, "camera_path": camera_path}
    tasks = [(b, str(out), input_opts, plan_opts, worker, outputs) for b in todo]
    done: set[str] = set()

    def _take(row: dict[str, Any]) -> bool:
        b = row["bag"]
        if row["status"] == "ok":
            row.setdefault("outputs", "new")
        else:
            note = _kept_note(b, outputs_for(b, out, write_bag, camera_path), fingerprint, custom_worker)
            row["outputs"] = "stale" if note else "none"
            if note:
                row["error"] = f"{row.get('error', '')}; {note}"
        rows.append(row)
        done.add(b)
        if on_result:
            on_result(row)
        return row["status"] != "error" or keep_going

    from ._signals import Terminated, held
    from .io.atomic import write_text_atomic

    # What the summary below needs, imported now.  A SIGTERM that lands while the calling process's own
    # bag imports a library leaves that library half-imported (PyYAML: its submodules stay registered,
    # the package is gone), and importing it again then fails ("partially initialized module 'yaml' has
    # no attribute 'error'"): in the `finally` below, that error would replace Terminated and no summary
    # would be written.
    _import_summary_readers()
    why_not_run = "not run: the batch stopped after a failure (use --keep-going)"
    try:
        if jobs <= 1 or len(tasks) <= 1:
            for t in tasks:
                if not _take(_run_task_here(t)):
                    break
        else:
            _run_parallel(tasks, jobs, _take, threads_per_job)
    except (Terminated, KeyboardInterrupt):
        # cancelled (scheduler, Ctrl-C): keep a truthful summary of what was done, then re-raise
        why_not_run = "not run: the batch was cancelled"
        raise
    finally:
        with held():  # a second SIGTERM / Ctrl-C waits until the summary is written (then it is raised)
            for b in todo:
                if b in done:
                    continue
                if why_not_run.endswith("cancelled") and current(b):
                    # finished writing while the batch was being cancelled: its outputs are complete
                    rows.append(with_metrics({"bag": b, "status": "ok", "outputs": "new",
                                              "error": "completed during cancellation"}, b))
                else:
                    note = _kept_note(b, outputs_for(b, out, write_bag, camera_path), fingerprint, custom_worker)
                    rows.append({"bag": b, "status": "cancelled", "outputs": "stale" if note else "none",
                                 "error": why_not_run + (f"; {note}" if note else "")})
            write_text_atomic(summary_path, format_summary(rows))
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    return BatchResult(rows=sorted(rows, key=lambda r: r["bag"]), summary_path=summary_path, counts=counts,
                       warnings=warnings)

"""Plan files: CSV (long format, for controllers and spreadsheets) and YAML (data + metadata).

CSV (``.csv``, and ``-`` = CSV on stdout): header ``tau,point,id,u,v,Z`` (``tau,t,point,id,u,v,Z`` when
the plan has a duration), one row per point per sample, samples in order, points in input order.
``point`` is the index in the input order, ``id`` the stable point id, ``u, v`` pixels (OpenCV origin)
with 6 decimals, ``Z`` the depth up to zeta (``%.9g``), ``tau`` and ``t`` (seconds) with ``%.10g``.
Appended columns (old readers keep working): with a duration ``du_dt,dv_dt`` (px/s, 6 decimals) and
``dZ_dt`` (depth units/s, ``%.9g``), the exact velocities of the written pixels; with normalised
coordinates ``x,y`` (``K^-1 [u, v, 1]`` of the undistorted pixels, ``%.9g``) and, with a duration,
``dx_dt,dy_dt`` (1/s).

YAML (``.yaml`` / ``.yml``): ``format: ibvsplan-plan``, ``format_version: 1``, the metadata (algorithm,
image_size, fov_full, fov (after margins), margins, zeta note, endpoint residual, visible, min clearance,
warnings, ids, theta, duration, K when known) and the data as columns: ``tau`` (T), ``t_s`` (T or null),
``u``, ``v``, ``Z`` (T rows of m), ``G`` (T rows of 9 values, G(tau) row-major), ``g`` and ``delta_g``
(T rows of 3), then the rates along the plan's clock (T rows of m): ``du_dt``, ``dv_dt``, ``dZ_dt`` with a
duration, ``du_dtau``, ``dv_dtau``, ``dZ_dtau`` without (metadata ``rates``: clock, units, pixels), and with
normalised coordinates ``x``, ``y`` and ``dx_dt``, ``dy_dt`` (or ``dx_dtau``, ``dy_dtau``) (metadata
``normalized``: K, note).  Same plan -> same bytes.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..core.planner import RATES_NOTE
from ..errors import InputError
from ..types import FOV, Margins, Plan
from .atomic import is_stdio, write_text_atomic
from .yamlio import dump_yaml, load_yaml_file

__all__ = ["write_plan", "plan_text", "read_plan", "read_plan_metadata", "plan_to_csv", "plan_to_yaml", "plan_to_yaml_dict", "plan_format", "FORMAT_VERSION"]

FORMAT_VERSION = 1
#: plans in ibvsplan's own layout are parsed directly (linear time) up to this size
PLAN_FILE_MAX_BYTES = 2_000_000_000


def plan_format(path: "str | os.PathLike[str]", role: str = "output") -> str:
    """``csv`` or ``yaml`` from the file name (``-`` = csv); InputError for anything else, whose hint suits the
    ``role`` of the file: ``output`` (a plan to write) or ``input`` (a plan to read)."""
    s = str(path)
    if is_stdio(s):
        return "csv"
    suffix = Path(s).suffix.lower()
    if suffix == ".csv":
        return "csv"
    if suffix in (".yaml", ".yml"):
        return "yaml"
    if role == "input":
        raise InputError(f"unknown plan format {suffix or '(no suffix)'!r}", where=s,
                         hint="give a plan written by `ibvsplan plan` (*.csv or *.yaml)")
    raise InputError(f"unknown plan format {suffix or '(no suffix)'!r}", where=s, hint="name the output *.csv, *.yaml or - (CSV on stdout)")


def _fmt_cols(a: np.ndarray, spec: str) -> np.ndarray:
    """Formatted strings of ``a`` (any shape); 0.0 added so that -0 never prints (fixed decimals round first)."""
    if spec.endswith("f"):
        a = np.round(a, int(spec[1:-1]))
    a = np.asarray(a, dtype=np.float64) + 0.0
    return np.array([format(x, spec) for x in a.ravel().tolist()], dtype=object).reshape(a.shape)


def csv_columns(plan: Plan) -> list[str]:
    """The CSV header of ``plan`` (see module doc)."""
    has_t = plan.t_s is not None
    cols = ["tau"] + (["t"] if has_t else []) + ["point", "id", "u", "v", "Z"]
    if has_t and plan.has_rates:
        cols += ["du_dt", "dv_dt", "dZ_dt"]
    if plan.xy_n is not None:
        cols += ["x", "y"]
        if has_t and plan.xy_dot_n is not None:
            cols += ["dx_dt", "dy_dt"]
    return cols


def plan_to_csv(plan: Plan) -> str:
    """The CSV text of ``plan`` (see module doc)."""
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    cols = csv_columns(plan)
    has_t = plan.t_s is not None
    wr.writerow(cols)
    ids = plan.ids
    tau_s = [f"{x:.10g}" for x in plan.tau]
    t_s = [f"{x:.10g}" for x in plan.t_s] if has_t else None
    # round first and add 0.0 so that tiny negatives print as 0.000000, never -0.000000
    u = np.round(plan.p_px[..., 0], 6) + 0.0
    v = np.round(plan.p_px[..., 1], 6) + 0.0
    Z = plan.Z_rel
    extra: list[np.ndarray] = []  # (T, m) string columns appended after Z, in header order
    if "du_dt" in cols:
        extra += [_fmt_cols(plan.p_dot_px[..., 0], ".6f"), _fmt_cols(plan.p_dot_px[..., 1], ".6f"),
                  _fmt_cols(plan.Z_dot_rel, ".9g")]
    if "x" in cols:
        extra += [_fmt_cols(plan.xy_n[..., 0], ".9g"), _fmt_cols(plan.xy_n[..., 1], ".9g")]
    if "dx_dt" in cols:
        extra += [_fmt_cols(plan.xy_dot_n[..., 0], ".9g"), _fmt_cols(plan.xy_dot_n[..., 1], ".9g")]
    for k in range(plan.T):
        lead = [tau_s[k]] + ([t_s[k]] if has_t else [])
        for i in range(plan.m):
            wr.writerow(lead + [str(i), ids[i], f"{u[k, i]:.6f}", f"{v[k, i]:.6f}", f"{Z[k, i]:.9g}"]
                        + [c[k, i] for c in extra])
    return buf.getvalue()


def plan_to_yaml_dict(plan: Plan, K: np.ndarray | None = None) -> dict[str, Any]:
    info = dict(plan.info)
    d: dict[str, Any] = {
        "format": "ibvsplan-plan",
        "format_version": FORMAT_VERSION,
        "algorithm": plan.algorithm,
        "samples": plan.T,
        "points": plan.m,
        "image_size": list(plan.image_size),
        "fov_full": plan.fov_full.as_dict(),
        "fov": plan.fov.as_dict(),
        "margins": plan.margins.as_dict(),
        "zeta_note": info.pop("zeta_note", "Z, g and delta_g share the geometry's unknown scale zeta; pixels do not depend on it"),
        "visible": plan.visible,
        "min_clearance_px": plan.min_clearance_px,
        "max_image_step_px": plan.max_image_step_px,
        "endpoint_residual_px": plan.endpoint_residual_px,
        "warnings": list(plan.warnings),
        "ids": list(plan.ids),
        "theta_deg": info.pop("theta_deg", None),
        "duration_s": float(plan.t_s[-1]) if plan.t_s is not None else None,
    }
    if K is None:
        K = info.pop("K", None)
    else:
        info.pop("K", None)
    if K is not None:
        d["K"] = np.asarray(K, dtype=np.float64)
    clock = "dt" if plan.t_s is not None else "dtau"
    if plan.has_rates:
        d["rates"] = {
            "clock": "t" if plan.t_s is not None else "tau",
            "keys": [f"du_{clock}", f"dv_{clock}", f"dZ_{clock}"],
            "units": "px/s and depth units (zeta)/s" if plan.t_s is not None else "px and depth units (zeta) per unit tau",
            "pixels": str(info.get("pixels", "those of u, v")),
            "note": info.pop("rates_note", RATES_NOTE),
        }
    normalized_K = info.pop("normalized_K", None)
    if plan.xy_n is not None:
        d["normalized"] = {
            "K": None if normalized_K is None else np.asarray(normalized_K, dtype=np.float64),
            "note": "x, y = K^-1 [u, v, 1] of the undistorted (pinhole) pixels, ViSP's normalised coordinates "
                    "(vpFeaturePoint::buildFrom(x, y, Z)); rates " + (f"dx_{clock}, dy_{clock}" if plan.xy_dot_n is not None else "not known"),
        }
    d["info"] = info
    d["tau"] = plan.tau
    d["t_s"] = plan.t_s
    d["u"] = plan.p_px[..., 0]
    d["v"] = plan.p_px[..., 1]
    d["Z"] = plan.Z_rel
    d["G"] = plan.G_0_from_tau.reshape(plan.T, 9)
    d["g"] = plan.g_0_from_tau
    d["delta_g"] = plan.delta_g
    if plan.has_rates:
        d[f"du_{clock}"] = plan.p_dot_px[..., 0]
        d[f"dv_{clock}"] = plan.p_dot_px[..., 1]
        d[f"dZ_{clock}"] = plan.Z_dot_rel
    if plan.xy_n is not None:
        d["x"] = plan.xy_n[..., 0]
        d["y"] = plan.xy_n[..., 1]
        if plan.xy_dot_n is not None:
            d[f"dx_{clock}"] = plan.xy_dot_n[..., 0]
            d[f"dy_{clock}"] = plan.xy_dot_n[..., 1]
    return d


_DATA_KEYS = ("tau", "t_s", "u", "v", "Z", "G", "g", "delta_g")
#: optional data columns, in file order (rates along the clock t or tau, normalised coordinates)
_OPTIONAL_DATA_KEYS = ("du_dt", "dv_dt", "dZ_dt", "du_dtau", "dv_dtau", "dZ_dtau", "x", "y", "dx_dt", "dy_dt",
                       "dx_dtau", "dy_dtau")


def _yaml_float(x: float) -> str:
    """repr(x) (shortest round-trip) spelled so that YAML 1.1 loaders read a float: '1e-05' -> '1.0e-05'."""
    s = repr(float(x))
    if "e" in s and "." not in s:
        s = s.replace("e", ".0e")
    return s


def _yaml_row(a: np.ndarray) -> str:
    return "[" + ", ".join(map(_yaml_float, a.tolist())) + "]"


def plan_to_yaml(plan: Plan, K: np.ndarray | None = None) -> str:
    """The YAML text: metadata through ``dump_yaml``, the numeric columns emitted directly as flow rows
    (PyYAML's pure-Python emitter needs seconds for m = 100, N = 1001; this needs ~0.1 s).  Floats are
    written with ``repr`` (exact round trip); same plan -> same bytes."""
    d = plan_to_yaml_dict(plan, K)
    meta = {k: v for k, v in d.items() if k not in _DATA_KEYS and k not in _OPTIONAL_DATA_KEYS}
    parts = ["# ibvsplan plan (Z, g, delta_g share the geometry's unknown scale zeta)\n", dump_yaml(meta)]
    for key in _DATA_KEYS + tuple(k for k in _OPTIONAL_DATA_KEYS if k in d):
        a = d[key]
        if a is None:
            parts.append(f"{key}: null\n")
        elif np.ndim(a) == 1:
            parts.append(f"{key}: {_yaml_row(np.asarray(a))}\n")
        else:
            parts.append(f"{key}:\n" + "".join(f"- {_yaml_row(r)}\n" for r in np.asarray(a)))
    return "".join(parts)


def write_plan(plan: Plan, path: "str | os.PathLike[str]", K: np.ndarray | None = None) -> None:
    """Write ``plan`` to ``path`` (.csv, .yaml/.yml, or ``-`` = CSV on stdout), atomically, deterministic bytes.

    ``K`` (optional intrinsics, metadata only) is stored in the YAML when given (or when ``plan.info['K']`` is set).
    """
    write_text_atomic(path, plan_text(plan, path, K))


def plan_text(plan: Plan, path: "str | os.PathLike[str]", K: np.ndarray | None = None) -> str:
    """The text :func:`write_plan` writes to ``path``: CSV or YAML by its suffix (``-`` = CSV)."""
    return plan_to_csv(plan) if plan_format(path) == "csv" else plan_to_yaml(plan, K)


def _plan_from_yaml(d: Any, where: str) -> Plan:
    from ..errors import GeometryError

    if not isinstance(d, dict) or d.get("format") != "ibvsplan-plan":
        raise InputError("not an ibvsplan plan file (missing 'format: ibvsplan-plan')", where=where)
    if int(d.get("format_version", 0)) > FORMAT_VERSION:
        raise InputError(f"plan format_version {d.get('format_version')} is newer than this ibvsplan ({FORMAT_VERSION})", where=where)
    try:
        T = len(d["tau"])
        u = np.asarray(d["u"], dtype=np.float64)
        v = np.asarray(d["v"], dtype=np.float64)
        info = dict(d.get("info") or {})
        if d.get("zeta_note") is not None:
            info["zeta_note"] = str(d["zeta_note"])
        if d.get("theta_deg") is not None:
            info["theta_deg"] = d["theta_deg"]
        if d.get("K") is not None:
            info["K"] = np.asarray(d["K"], dtype=np.float64)
        timed = d.get("t_s") is not None
        clock = "dt" if timed else "dtau"
        rates = {}
        if all(f"{c}_{clock}" in d for c in ("du", "dv", "dZ")):
            rates["p_dot_px"] = np.stack([np.asarray(d[f"du_{clock}"], dtype=np.float64),
                                          np.asarray(d[f"dv_{clock}"], dtype=np.float64)], axis=-1)
            rates["Z_dot_rel"] = d[f"dZ_{clock}"]
        if "x" in d and "y" in d:
            rates["xy_n"] = np.stack([np.asarray(d["x"], dtype=np.float64), np.asarray(d["y"], dtype=np.float64)], axis=-1)
            if f"dx_{clock}" in d and f"dy_{clock}" in d:
                rates["xy_dot_n"] = np.stack([np.asarray(d[f"dx_{clock}"], dtype=np.float64),
                                              np.asarray(d[f"dy_{clock}"], dtype=np.float64)], axis=-1)
            nk = (d.get("normalized") or {}).get("K") if isinstance(d.get("normalized"), dict) else None
            if nk is not None:
                info["normalized_K"] = np.asarray(nk, dtype=np.float64)
        return Plan(
            tau=d["tau"],
            p_px=np.stack([u, v], axis=-1),
            Z_rel=d["Z"],
            G_0_from_tau=np.asarray(d["G"], dtype=np.float64).reshape(T, 3, 3),
            g_0_from_tau=d["g"],
            delta_g=d["delta_g"],
            algorithm=str(d["algorithm"]),
            fov=FOV(**d["fov"]),
            fov_full=FOV(**d["fov_full"]),
            margins=Margins(**d["margins"]),
            ids=tuple(str(i) for i in d["ids"]),
            image_size=tuple(d["image_size"]),
            t_s=d.get("t_s"),
            endpoint_residual_px=float(d.get("endpoint_residual_px", 0.0)),
            warnings=tuple(d.get("warnings") or ()),
            info=info,
            **rates,
        )
    except KeyError as exc:
        raise InputError(f"plan file lacks key {exc.args[0]!r}", where=where) from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"malformed plan file ({exc})", where=where) from None
    except GeometryError as exc:
        raise InputError(f"invalid plan data: {exc.what}", where=where) from None


def _plan_from_csv(path: str) -> Plan:
    """Best effort: the CSV has no G, g, FOV or image size (G(tau) = I, g = delta_g = 0; FOV = data bounding box)."""
    from .yamlio import max_file_bytes, read_text_file

    text = read_text_file(path, "plan file", cap=max(max_file_bytes(), PLAN_FILE_MAX_BYTES))
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or not {"tau", "point", "u", "v", "Z"} <= set(rows[0]):
        raise InputError("CSV plan needs a header with tau,point,u,v,Z", where=path)
    col = {name: j for j, name in enumerate(rows[0])}
    body = [r for r in rows[1:] if r]
    try:
        tau_all = np.array([float(r[col["tau"]]) for r in body])
        pt = np.array([int(r[col["point"]]) for r in body])
        u = np.array([float(r[col["u"]]) for r in body])
        v = np.array([float(r[col["v"]]) for r in body])
        Z = np.array([float(r[col["Z"]]) for r in body])
        t_all = np.array([float(r[col["t"]]) for r in body]) if "t" in col else None
        opt = {name: np.array([float(r[col[name]]) for r in body]) for name in ("du_dt", "dv_dt", "dZ_dt", "x", "y", "dx_dt", "dy_dt")
               if name in col}
    except (ValueError, IndexError) as exc:
        raise InputError(f"malformed CSV plan ({exc})", where=path) from None
    m = int(pt.max()) + 1 if pt.size else 0
    if m == 0 or len(body) % m or not np.array_equal(pt, np.tile(np.arange(m), len(body) // m)):
        raise InputError("CSV plan rows must be grouped by sample with points 0..m-1 in order", where=path)
    T = len(body) // m
    ids = tuple(body[i][col["id"]] for i in range(m)) if "id" in col else tuple(str(i) for i in range(m))
    p = np.stack([u, v], axis=-1).reshape(T, m, 2)
    rates: dict[str, Any] = {}
    if t_all is not None and {"du_dt", "dv_dt", "dZ_dt"} <= set(opt):
        rates["p_dot_px"] = np.stack([opt["du_dt"], opt["dv_dt"]], axis=-1).reshape(T, m, 2)
        rates["Z_dot_rel"] = opt["dZ_dt"].reshape(T, m)
    if {"x", "y"} <= set(opt):
        rates["xy_n"] = np.stack([opt["x"], opt["y"]], axis=-1).reshape(T, m, 2)
        if t_all is not None and {"dx_dt", "dy_dt"} <= set(opt):
            rates["xy_dot_n"] = np.stack([opt["dx_dt"], opt["dy_dt"]], axis=-1).reshape(T, m, 2)
    lo, hi = p.reshape(-1, 2).min(axis=0), p.reshape(-1, 2).max(axis=0)
    box = FOV(float(lo[0]), max(float(hi[0]), float(lo[0]) + 1.0), float(lo[1]), max(float(hi[1]), float(lo[1]) + 1.0))
    size = (int(np.ceil(box.u_max)) + 1, int(np.ceil(box.v_max)) + 1)
    return Plan(
        tau=tau_all[::m], p_px=p, Z_rel=Z.reshape(T, m), G_0_from_tau=np.broadcast_to(np.eye(3), (T, 3, 3)),
        g_0_from_tau=np.zeros((T, 3)), delta_g=np.zeros((T, 3)), algorithm="unknown", fov=box, fov_full=box,
        margins=Margins(), ids=ids, image_size=size, t_s=None if t_all is None else t_all[::m],
        warnings=("read from CSV: G(tau), g(tau), delta_g, FOV and image size are unknown (placeholders)",),
        info={"source": "csv"}, **rates,
    )


def _parse_floats(s: str) -> np.ndarray:
    return np.array(s.split(","), dtype=np.float64) if s.strip() else np.zeros(0)


def _fast_yaml(text: str) -> dict[str, Any] | None:
    """Parse a plan written by :func:`plan_to_yaml` quickly: YAML for the metadata, direct float parsing
    for the data columns.  Returns None when the text does not have that exact layout (then the caller
    falls back to a full YAML load)."""
    lines = text.split("\n")
    start = next((k for k, ln in enumerate(lines) if ln.startswith("tau: ")), None)
    if start is None:
        return None
    from .yamlio import parse_yaml

    meta = parse_yaml("\n".join(lines[:start]), "<plan metadata>", "plan file", allow_aliases=False)
    if not isinstance(meta, dict):
        return None
    data: dict[str, Any] = {}
    key: str | None = None
    rows: list[str] = []

    def flush() -> None:
        if key is not None:
            flat = _parse_floats(",".join(rows))
            data[key] = flat.reshape(len(rows), -1) if rows else np.zeros((0, 0))

    for ln in lines[start:]:
        if not ln:
            continue
        if key is not None and ln.startswith("- [") and ln.endswith("]"):
            rows.append(ln[3:-1])
            continue
        if ln.startswith((" ", "-", "#")) or ":" not in ln:
            return None
        flush()
        key, rows = None, []
        k, rest = ln.split(":", 1)
        rest = rest.strip()
        if rest == "null":
            data[k] = None
        elif rest.startswith("[") and rest.endswith("]"):
            data[k] = _parse_floats(rest[1:-1])
        elif rest == "":
            key = k
        else:
            return None
    flush()
    if not set(_DATA_KEYS) <= set(data) <= set(_DATA_KEYS) | set(_OPTIONAL_DATA_KEYS):
        return None
    meta.update(data)
    return meta


def read_plan_metadata(path: "str | os.PathLike[str]") -> dict[str, Any] | None:
    """The metadata of a YAML plan written by ibvsplan (everything before its data columns), or None when
    ``path`` is not one.  Reads only the head of the file (a few kB, however long the plan)."""
    from ..errors import IbvsplanError
    from .yamlio import parse_yaml

    head: list[str] = []
    try:
        with open(path, encoding="utf-8") as f:
            for ln in f:
                if ln.startswith("tau:"):
                    break
                head.append(ln)
                if len(head) > 100_000:
                    return None
        meta = parse_yaml("".join(head), str(path), "plan file", allow_aliases=False)
    except (OSError, UnicodeDecodeError, IbvsplanError):
        return None
    return meta if isinstance(meta, dict) and meta.get("format") == "ibvsplan-plan" else None


def read_plan(path: "str | os.PathLike[str]") -> Plan:
    """Read a plan written by :func:`write_plan` (YAML exactly; CSV best effort, see _plan_from_csv).

    ``-`` reads a YAML plan from stdin.  A plan in the layout ibvsplan writes is parsed directly (any
    size); other YAML goes through the generic loader, with the size cap and without aliases.
    """
    from .yamlio import max_file_bytes, parse_yaml, read_text_file

    s = str(path)
    fmt = plan_format(s, role="input") if not is_stdio(s) else "yaml"
    if fmt == "csv":
        return _plan_from_csv(s)
    text = read_text_file(s, "plan file", cap=max(max_file_bytes(), PLAN_FILE_MAX_BYTES))
    try:
        d = _fast_yaml(text)
    except (ValueError, TypeError):
        d = None
    except Exception:  # noqa: BLE001 - malformed YAML in the metadata: the full loader reports it below
        d = None
    if d is None:
        if len(text.encode("utf-8")) > max_file_bytes():
            raise InputError(f"plan file is not in the layout ibvsplan writes and too big ({len(text) / 1e6:.1f} MB) "
                             "for the generic YAML reader", where=s,
                             hint="write it with ibvsplan, or raise the limit with IBVSPLAN_MAX_FILE_MB=N")
        d = parse_yaml(text, s, "plan file", allow_aliases=False)
    return _plan_from_yaml(d, s)

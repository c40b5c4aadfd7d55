"""The two-view stage's contract: its output (:class:`TwoViewModel`), the keywords of a route call
(:class:`RouteConfig`) and the routes registry (:data:`TWO_VIEW_ROUTES`, :func:`register_route`,
:func:`two_view_model`).

A route is a function ``route(p0_px, p1_px, calibration, **options) -> TwoViewModel`` that registers itself here
with ``@register_route(name, needs_K=...)`` in its own module (``twoview``: the calibrated route ``essential``;
``probe``; ``infinity``; ``target_pose``: ``target``).  This module imports no route: :mod:`ibvsplan.estimation.routes` imports them on demand (the
pipeline imports that one), so a route may import the contract without closing an import circle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..errors import EstimationError

__all__ = ["TwoViewModel", "RouteConfig", "TWO_VIEW_ROUTES", "K_FREE_ROUTES", "register_route", "route_needs_K",
           "two_view_model", "RANSAC_PX"]

#: the default inlier threshold of every route (px; ``--ransac-px``)
RANSAC_PX = 1.5

@dataclass(frozen=True)
class TwoViewModel:
    """Output contract of the two-view stage (any route): what the planner needs, per inlier.

    ``route``: the route's name (``essential``: essential matrix / homography with a K; issue 9 adds K-free
    routes); ``model``: ``essential | homography | rotation`` (or the route's own name);
    ``G_0_from_1`` (3, 3), ``g_0_from_1`` (3,) (paper eq. 3, frame 0 = initial); ``inliers`` (k,) sorted
    indices into the points given to the route; ``Z0_rel``, ``Z1_rel`` (k,) > 0 depths up to zeta;
    ``residual_px`` (k,); ``depths``: ``observable`` or ``unobservable`` (g = 0: the image paths do not depend
    on them; Z1 = 1); ``R_0_from_1``, ``t_0_from_1``: the Euclidean motion when a K was used (else None);
    ``method``: set by a route that does not use the calibration stage's K (else None); ``candidates``: sorted
    indices of the points the inliers were drawn from, when the route used the others for something else (the
    far matches of the ``infinity`` route fix G and get no depth; None = every point given), so that the
    evidence counts the right matches; ``checks``: the route's own numbers (the ``probe`` route's
    pure-translation test, coplanarity guard and G uncertainty; the ``infinity`` route's far-homography fit),
    recorded in the report under the route's name."""

    route: str
    model: str
    G_0_from_1: np.ndarray
    g_0_from_1: np.ndarray
    inliers: np.ndarray
    Z0_rel: np.ndarray
    Z1_rel: np.ndarray
    residual_px: np.ndarray
    theta_deg: float
    depths: str = "observable"
    R_0_from_1: np.ndarray | None = None
    t_0_from_1: np.ndarray | None = None
    num_inliers_E: int = 0
    num_inliers_H: int = 0
    parallax_deg: float | None = None
    homography_solutions: tuple = ()
    homography_choice: int | None = None
    method: str | None = None
    warnings: tuple[str, ...] = ()
    candidates: np.ndarray | None = None
    checks: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        from ..types import as_array

        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen)
        if self.candidates is not None:
            cand = np.asarray(self.candidates, dtype=np.int64).ravel()
            if cand.size and (cand.min() < 0 or np.any(np.diff(cand) <= 0)):
                raise ValueError("TwoViewModel.candidates must be sorted unique non-negative indices")
            cand.setflags(write=False)
            set_("candidates", cand)
        set_("checks", dict(self.checks))
        set_("G_0_from_1", as_array(self.G_0_from_1, (3, 3), "G"))
        set_("g_0_from_1", as_array(self.g_0_from_1, (3,), "g"))
        inl = np.asarray(self.inliers, dtype=np.int64).ravel()
        if inl.size and (inl.min() < 0 or np.any(np.diff(inl) <= 0)):
            raise ValueError("TwoViewModel.inliers must be sorted unique non-negative indices")
        inl.setflags(write=False)
        set_("inliers", inl)
        k = inl.size
        for name in ("Z0_rel", "Z1_rel", "residual_px"):
            set_(name, as_array(getattr(self, name), (k,), name))
        if np.any(self.Z0_rel <= 0) or np.any(self.Z1_rel <= 0):
            raise ValueError("TwoViewModel depths must be positive")
        if self.depths not in ("observable", "unobservable"):
            raise ValueError(f"bad depths flag {self.depths!r}")
        if self.R_0_from_1 is not None:
            set_("R_0_from_1", as_array(self.R_0_from_1, (3, 3), "R"))
        if self.t_0_from_1 is not None:
            set_("t_0_from_1", as_array(self.t_0_from_1, (3,), "t"))
        set_("homography_solutions", tuple(self.homography_solutions))
        set_("warnings", tuple(self.warnings))

    @property
    def n(self) -> int:
        return int(self.inliers.size)

    @property
    def n_candidates(self) -> int | None:
        """How many points the inliers were drawn from (None: all the points given to the route)."""
        return None if self.candidates is None else int(self.candidates.size)


@dataclass(frozen=True)
class RouteConfig:
    """The keywords a two-view route is called with (one object for the pipeline's calls of one estimate).

    ``homography_solution``: ``auto | 1 | 2`` (the calibrated route's planar decomposition); ``ransac_px``: the
    inlier threshold (px; a route raises it to 3 px for ``exact`` target corners); ``exact``: the points are
    target corners; ``static``: the motion stage found that nothing moves; ``extra``: route-specific keywords
    (``p2_px`` the probe view's points, ``far_mask`` the far matches, ``image_size``, a caller's route options)."""

    homography_solution: "str | int" = "auto"
    ransac_px: float = RANSAC_PX
    exact: bool = False
    static: bool = False
    extra: Mapping[str, Any] = field(default_factory=dict)

    def keywords(self) -> dict[str, Any]:
        """The keyword arguments of the route call, in the order the routes document them."""
        return {"homography_solution": self.homography_solution, "ransac_px": self.ransac_px, "exact": self.exact,
                "static": self.static, **self.extra}


#: name -> route(p0_px, p1_px, calibration, **options) -> TwoViewModel.  A route receives the ideal pixels of
#: the matches chosen by the motion stage and the calibration stage's result; it may ignore K (set
#: ``TwoViewModel.method``).  Unknown options must be accepted (``**options``) so that routes stay pluggable.
TWO_VIEW_ROUTES: dict = {}
#: routes registered with ``needs_K=False``: the pipeline then skips self-calibration and writes K only when one
#: was given (file, bag CameraInfo, --focal); it is then used for the undistortion and the camera path only
K_FREE_ROUTES: set = set()


def register_route(name: str, *, needs_K: bool = True):
    """Decorator: register a two-view route under ``name`` (see ``TWO_VIEW_ROUTES``).  ``needs_K=False``: the
    route finds G without the calibration stage's K (``K_FREE_ROUTES``)."""

    def deco(fn):
        TWO_VIEW_ROUTES[name] = fn
        if needs_K:
            K_FREE_ROUTES.discard(name)
        else:
            K_FREE_ROUTES.add(name)
        return fn

    return deco


def route_needs_K(name: str) -> bool:
    """Does the two-view route ``name`` use the calibration stage's K for G?"""
    return name not in K_FREE_ROUTES


def two_view_model(p0_px: np.ndarray, p1_px: np.ndarray, calibration, route: str = "essential",
                   config: "RouteConfig | None" = None, **options) -> TwoViewModel:
    """Stage 4: G, g and depths from matched ideal pixels ``p0_px``, ``p1_px`` (k, 2) by the named route.

    ``config``: the keywords every route receives (:class:`RouteConfig`); ``options``: more keywords for the
    route (a keyword in both is a TypeError, as a repeated keyword is)."""
    try:
        fn = TWO_VIEW_ROUTES[route]
    except KeyError:
        raise EstimationError(f"unknown two-view route {route!r}", hint=f"use one of {sorted(TWO_VIEW_ROUTES)}") from None
    given = {} if config is None else config.keywords()
    return fn(np.asarray(p0_px, np.float64).reshape(-1, 2), np.asarray(p1_px, np.float64).reshape(-1, 2), calibration,
              **given, **options)


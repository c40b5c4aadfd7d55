"""Every two-view route, made known on demand: the pipeline asks here (not the registry alone) for a route.

Each route registers itself in :data:`ibvsplan.estimation.registry.TWO_VIEW_ROUTES` when its module is imported;
this module knows which module holds which route and imports it when the route is first asked for (an estimate
imports the one route it runs: start-up time), or all of them for a name it does not know (so that the registry's
"unknown route" error lists every route).  The registry never imports a route: no import circle.

    essential  ``twoview``   essential matrix / homography / rotation with the calibration stage's K
    probe      ``probe``     the translation probe: three views, no K (issue 9)
    infinity   ``infinity``  points at infinity: the far matches' homography is G, no K (issue 9)
    target     ``target_pose``  a calibrated target's motion from its geometry: PnP on each view (issue 16)

A new route: a module with a function decorated ``@register_route("name", needs_K=...)`` (copy
``infinity.infinity_route``: the smallest), and its import in :func:`load`.
"""

from __future__ import annotations

import numpy as np

from . import registry
from .registry import K_FREE_ROUTES, TWO_VIEW_ROUTES, RouteConfig, TwoViewModel

__all__ = ["TWO_VIEW_ROUTES", "K_FREE_ROUTES", "RouteConfig", "TwoViewModel", "ROUTE_NAMES", "load", "route_needs_K",
           "two_view_model"]

#: the built-in routes (their modules are imported by :func:`load`)
ROUTE_NAMES = ("essential", "probe", "infinity", "target")


def load(name: str | None = None) -> None:
    """Make route ``name`` known (import its module); a name that is no built-in route and not registered yet
    (or None): every route module."""
    if name in TWO_VIEW_ROUTES:
        return
    if name in (None, "essential") or name not in ROUTE_NAMES:
        from . import twoview  # noqa: F401  (imported for its @register_route)
    if name in (None, "probe") or name not in ROUTE_NAMES:
        from . import probe  # noqa: F401
    if name in (None, "infinity") or name not in ROUTE_NAMES:
        from . import infinity  # noqa: F401
    if name in (None, "target") or name not in ROUTE_NAMES:
        from . import target_pose  # noqa: F401


def route_needs_K(name: str) -> bool:
    """Does the two-view route ``name`` use the calibration stage's K for G?"""
    load(name)
    return registry.route_needs_K(name)


def two_view_model(p0_px: np.ndarray, p1_px: np.ndarray, calibration, route: str = "essential",
                   config: RouteConfig | None = None, **options) -> TwoViewModel:
    """Stage 4 by the named route (:func:`ibvsplan.estimation.registry.two_view_model`), its module imported first."""
    load(route)
    return registry.two_view_model(p0_px, p1_px, calibration, route, config, **options)

"""Every two-view route, registered: import this module (not the registry alone) before estimating.

Each route registers itself in :data:`ibvsplan.estimation.registry.TWO_VIEW_ROUTES` when its module is imported;
this module imports them all, so the registry never imports a route (no import circle) and the pipeline has
one place that makes the routes known.  A new route: a module with a function decorated
``@register_route("name", needs_K=...)`` (copy ``infinity.infinity_route``: the smallest), imported here.

    essential  ``twoview``   essential matrix / homography / rotation with the calibration stage's K
    probe      ``probe``     the translation probe: three views, no K (issue 9)
    infinity   ``infinity``  points at infinity: the far matches' homography is G, no K (issue 9)
"""

from __future__ import annotations

from . import infinity, probe, twoview  # noqa: F401  (imported for their @register_route)
from .registry import K_FREE_ROUTES, TWO_VIEW_ROUTES, RouteConfig, TwoViewModel, route_needs_K, two_view_model

__all__ = ["TWO_VIEW_ROUTES", "K_FREE_ROUTES", "RouteConfig", "TwoViewModel", "route_needs_K", "two_view_model"]

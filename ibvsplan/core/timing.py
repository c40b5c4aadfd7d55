"""tau sampling and the time parameterisation for a controller.

Without a duration the plan is sampled uniformly in tau.  With ``duration_s`` the samples are uniform in
time ``t`` and ``tau(t) = 10 s^3 - 15 s^4 + 6 s^5`` with ``s = t / duration`` (quintic: zero velocity and
zero acceleration at both ends, so a controller starts and stops smoothly).
"""

from __future__ import annotations

import numpy as np

__all__ = ["quintic", "smoothstep", "sample_tau"]


def quintic(s: np.ndarray) -> np.ndarray:
    """10 s^3 - 15 s^4 + 6 s^5 on [0, 1] (exactly 0 and 1 at the ends)."""
    s = np.asarray(s, dtype=np.float64)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def smoothstep(s: np.ndarray) -> np.ndarray:
    """3 s^2 - 2 s^3: the end-point residual blend weight (0 -> 1, zero slope at both ends)."""
    s = np.asarray(s, dtype=np.float64)
    return s * s * (3.0 - 2.0 * s)


def sample_tau(samples: int, duration_s: float | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """(tau (T,), t_s (T,) or None).  tau[0] = 0 and tau[-1] = 1 exactly."""
    if int(samples) != samples or samples < 2:
        raise ValueError(f"samples must be an integer >= 2, got {samples!r}")
    s = np.linspace(0.0, 1.0, int(samples))
    s[0], s[-1] = 0.0, 1.0
    if duration_s is None:
        return s, None
    if not (np.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration_s!r}")
    tau = quintic(s)
    tau[0], tau[-1] = 0.0, 1.0
    return tau, s * float(duration_s)

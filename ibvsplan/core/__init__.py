"""Pure planning math (numpy only, no I/O, no printing): G(tau) interpolation, algorithms, planner, metrics."""

from __future__ import annotations

__all__ = ["plan", "ALGORITHMS"]


def __getattr__(name: str):
    if name == "plan":
        from .planner import plan

        return plan
    if name == "ALGORITHMS":
        from .algorithms import ALGORITHMS

        return ALGORITHMS
    raise AttributeError(name)

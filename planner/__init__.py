"""swarmbarrier planner: scenario geometry, layouts, bounds, assignment, executor.

``from planner import plan, fly`` is the short way in (:mod:`planner.facade`). The names
load on first use, so importing the package (as every CLI's ``--help`` does) stays cheap.
"""

from __future__ import annotations

__all__ = ["Scenario", "Plan", "plan", "fly"]

_LAZY = {"Scenario": "planner.model.scenario", "Plan": "planner.plans",
         "plan": "planner.facade", "fly": "planner.facade"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'planner' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))

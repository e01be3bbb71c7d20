"""Metrics, experiments, figures and the CLIs that read results.

``from analysis import evaluate`` judges a flight (:func:`evaluate`); the name loads on first
use, so importing the package stays cheap.
"""

from __future__ import annotations

__all__ = ["evaluate", "Metrics"]


def evaluate(result):
    """Per-trial metrics of a flight (:func:`analysis.metrics.run_metrics`): coverage, time to
    the full barrier, the barrier at the threat's arrival, violations, collisions and the
    kinematic audit. ``.to_dict()`` gives mean, std, min and max of each over the trials."""
    from analysis.metrics import run_metrics

    return run_metrics(result)


def __getattr__(name: str):
    if name == "Metrics":
        from analysis.metrics import RunMetrics

        globals()["Metrics"] = RunMetrics
        return RunMetrics
    raise AttributeError(f"module 'analysis' has no attribute {name!r}")

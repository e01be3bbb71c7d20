"""Sobol indices and Morris screening of the study's outputs (SALib), the most influential
parameters, and how they read in the printed summary.

An index whose 95 % half-width exceeds the index itself is *unresolved*: the design cannot
tell it from zero or from an index twice as large; the summary prints it as ``n/r``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from analysis.sensitivity.design import StudyConfig
from analysis.sensitivity.params import LAWS, OUTPUTS

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["UNRESOLVED", "resolved", "sobol_indices", "morris_indices", "analyze",
           "top_parameters", "top_text"]

#: How the summary prints an unresolved index (:func:`resolved`).
UNRESOLVED = "n/r"


def resolved(value: float, conf: float) -> bool:
    """Whether an index is resolved: its 95 % half-width ``conf`` is no wider than the
    index itself (an index without an interval, ``conf`` NaN, counts as resolved)."""
    return not (conf > abs(value))


def _analysis_seed(seed: int) -> int:
    # SALib's sobol.analyze falls back to the global numpy stream for a falsy seed (0)
    return int(np.random.SeedSequence([int(seed), 12]).generate_state(1)[0]) or 1


def _constant(Y: np.ndarray) -> bool:
    """Whether ``Y`` is constant up to rounding (its spread below 1e-12 of its size), so
    that a variance decomposition means nothing."""
    return bool(np.ptp(Y) <= 1e-12 * max(1.0, float(np.max(np.abs(Y)))))


def sobol_indices(problem: dict, Y, *, resamples: int = 200, seed: int = 0) -> dict:
    """First-order and total Sobol indices with 95 % bootstrap half-widths:
    ``{"S1", "S1_conf", "ST", "ST_conf"}``, each ``(D,)`` (SALib ``sobol.analyze``,
    ``calc_second_order=False``). An output constant over the base samples ``A`` and ``B``
    has no indices (NaN): the estimators divide by its variance there."""
    Y = np.asarray(Y, dtype=float)
    d = problem["num_vars"]
    if not np.isfinite(Y).all():
        raise ValueError("Y holds a non-finite value")
    if Y.size % (d + 2):
        raise ValueError(f"Y holds {Y.size} values, not a multiple of D + 2 = {d + 2} (the "
                         "Saltelli blocks of sample_design)")
    # the estimators divide by the variance over the base samples A and B
    if _constant(np.r_[Y[0::d + 2], Y[d + 1::d + 2]]):
        nan = np.full(d, np.nan)
        return {"S1": nan, "S1_conf": nan, "ST": nan, "ST_conf": nan}
    from SALib.analyze import sobol

    si = sobol.analyze(problem, Y, calc_second_order=False, num_resamples=resamples,
                       conf_level=0.95, seed=_analysis_seed(seed))
    return {k: np.asarray(si[k], dtype=float) for k in ("S1", "S1_conf", "ST", "ST_conf")}


def morris_indices(problem: dict, X, Y, *, num_levels: int = 4, resamples: int = 200,
                   seed: int = 0) -> dict:
    """Morris elementary effects: ``{"mu_star", "mu_star_conf", "sigma", "mu"}``
    (SALib ``morris.analyze``, 95 % bootstrap of ``mu_star``). A constant output: NaN."""
    Y = np.asarray(Y, dtype=float)
    d = problem["num_vars"]
    if not np.isfinite(Y).all():
        raise ValueError("Y holds a non-finite value")
    if _constant(Y):
        nan = np.full(d, np.nan)
        return {"mu_star": nan, "mu_star_conf": nan, "sigma": nan, "mu": nan}
    from SALib.analyze import morris

    si = morris.analyze(problem, np.asarray(X, dtype=float), Y, num_resamples=resamples,
                        conf_level=0.95, num_levels=num_levels, seed=_analysis_seed(seed))
    return {k: np.asarray(si[k], dtype=float) for k in ("mu_star", "mu_star_conf", "sigma",
                                                         "mu")}


def analyze(cfg: StudyConfig, samples: "pd.DataFrame") -> "pd.DataFrame":
    """Tidy indices of every law and output: columns ``law, output, parameter, index,
    value, conf`` (``index`` S1/ST for Sobol, mu_star/sigma/mu for Morris; ``conf`` the 95 %
    half-width, NaN where SALib gives none; NaN values for a constant output)."""
    import pandas as pd

    names = cfg.names
    X = samples[names].to_numpy(float)
    rows = []
    for law in LAWS:
        for out in OUTPUTS:
            Y = samples[f"{law}.{out}"].to_numpy(float)
            if cfg.method == "sobol":
                si = sobol_indices(cfg.problem, Y, resamples=cfg.resamples, seed=cfg.seed)
                pairs = (("S1", "S1_conf"), ("ST", "ST_conf"))
            else:
                si = morris_indices(cfg.problem, X, Y, num_levels=cfg.num_levels,
                                    resamples=cfg.resamples, seed=cfg.seed)
                pairs = (("mu_star", "mu_star_conf"), ("sigma", None), ("mu", None))
            for j, p in enumerate(names):
                for idx, conf in pairs:
                    rows.append({"law": law, "output": out, "parameter": p, "index": idx,
                                 "value": float(si[idx][j]),
                                 "conf": float(si[conf][j]) if conf else np.nan})
    return pd.DataFrame(rows)


def top_parameters(indices: "pd.DataFrame", k: int = 3) -> "pd.DataFrame":
    """The ``k`` most influential parameters per law and output, by ``ST`` (Morris:
    ``mu_star``), with the value, its 95 % half-width and whether it is :func:`resolved`. A
    parameter whose index is 0 (to 1e-12: no evaluation pair of the design saw it change the
    output) is not listed, so an output may list fewer than ``k``; outputs constant over the
    design list none."""
    import pandas as pd

    key = "ST" if (indices["index"] == "ST").any() else "mu_star"
    sub = indices[(indices["index"] == key) & (indices["value"] > 1e-12)]
    rows = []
    for (law, out), g in sub.groupby(["law", "output"], sort=False):
        g = g.sort_values("value", ascending=False, kind="stable").head(k)
        for rank, r in enumerate(g.itertuples(), start=1):
            rows.append({"law": law, "output": out, "rank": rank, "parameter": r.parameter,
                         "index": key, "value": r.value, "conf": r.conf,
                         "resolved": resolved(r.value, r.conf)})
    return pd.DataFrame(rows, columns=["law", "output", "rank", "parameter", "index", "value",
                                       "conf", "resolved"])


def _item(r) -> str:
    interval = f"{r.value:.3f} ± {r.conf:.3f}" if not math.isnan(r.conf) else f"{r.value:.3f}"
    if r.resolved:
        return f"{r.parameter} {r.index} = {interval}"
    return f"{r.parameter} {r.index} = {UNRESOLVED} ({interval})"


def top_text(indices: "pd.DataFrame", k: int = 3) -> str:
    """The summary of :func:`top_parameters`: one line per law and output; an unresolved
    index reads ``n/r`` (its value and interval in parentheses), explained in a last line."""
    top = top_parameters(indices, k)
    lines = []
    for law in LAWS:
        for out in OUTPUTS:
            g = top[(top["law"] == law) & (top["output"] == out)]
            sub = indices[(indices["law"] == law) & (indices["output"] == out)]
            if sub["value"].isna().all():
                where = "base samples" if (sub["index"] == "ST").any() else "samples"
                lines.append(f"{law:12s} {out:24s} no indices: constant over the design's "
                             f"{where}")
                continue
            items = ", ".join(_item(r) for r in g.itertuples())
            rest = ("" if len(g) >= k else ", the rest 0" if len(g) else
                    "ST = 0 for every parameter (no evaluation pair saw it change)")
            lines.append(f"{law:12s} {out:24s} {items}{rest}")
    if not top["resolved"].all():
        lines.append(f"{UNRESOLVED}: not resolved, the 95 % interval is wider than the index "
                     "itself (the design is too small to rank it)")
    return "\n".join(lines)

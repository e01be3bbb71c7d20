"""The verification document of one flown trial (docs/verification.md): tracking error per
UAV and per phase, continuous-time separation, ground clearance, arrival on the slots and
the barrier against the threat, the per-axis audit at the plan's ``dt``."""

from __future__ import annotations

import numpy as np

from planner.verify.metrics import (arrival_times, ground_clearance, separation,
                                    tracking_errors)

__all__ = ["measure_trial", "reference_separation", "tight_spots", "ARRIVAL_TOL_M"]

#: [m] a UAV has arrived on its slot once it stays this close to it
ARRIVAL_TOL_M = 0.25


def _phase_of(ref, t: np.ndarray) -> np.ndarray:
    idx = np.clip(np.searchsorted(ref.t, t + 1e-9, side="right") - 1, 0, len(ref.t) - 1)
    return ref.phase[idx]


def _per_phase(ref, t, err: dict) -> list[dict]:
    tag = _phase_of(ref, t)
    rows = []
    for idx, name in enumerate(ref.phase_names):
        sel = tag == idx
        if not sel.any():
            continue
        h, v = err["series"]["horizontal"][sel], err["series"]["vertical"][sel]
        rows.append({"phase": name, "t_start_s": float(t[sel][0]), "t_end_s": float(t[sel][-1]),
                     "horizontal_max_m": float(h.max()),
                     "horizontal_p99_m": float(np.percentile(h, 99)),
                     "vertical_max_m": float(v.max()),
                     "vertical_p99_m": float(np.percentile(v, 99)),
                     "total_max_m": float(err["series"]["total"][sel].max())})
    return rows


def _audit(ref, t, flown) -> list[dict]:
    """The executor's per-axis audit (planner.mission.result.axis_audit) of the flown
    trajectory sampled at the plan's ``dt``, per phase, against the profile."""
    from planner.mission.result import axis_audit, limit_excess

    every = int(round(ref.dt / (t[1] - t[0])))
    coarse = flown[::every]
    rows = []
    for name, (k0, k1) in ref.windows.items():
        k1 = min(k1, len(coarse) - 1)
        if k1 <= k0:
            continue
        audit = axis_audit(coarse[k0:k1 + 1], ref.dt)
        rows.append({"phase": name, **audit,
                     "exceeded": {k: list(v) for k, v in limit_excess(audit, ref.profile).items()}})
    return rows


def _arrival(ref, t, flown) -> dict:
    every = int(round(ref.dt / (t[1] - t[0])))
    if "transit" not in ref.windows:
        return {}
    first = ref.windows["transit"][0] * every
    last = ref.windows.get("hold", ref.windows["transit"])[1] * every
    last = min(last, len(t) - 1)
    flown_at = arrival_times(flown, t, ref.slots, ARRIVAL_TOL_M, (first, last))
    planned = arrival_times(ref.at(t), t, ref.slots, ARRIVAL_TOL_M, (first, last))
    both = np.isfinite(flown_at) & np.isfinite(planned)
    late = np.where(both, flown_at - np.where(both, planned, 0.0), -np.inf)
    barrier = float(flown_at.max())
    out = {"tolerance_m": ARRIVAL_TOL_M, "planned_barrier_s": ref.barrier_s,
           "flown_barrier_s": barrier,
           "arrival_late_s": ({"max": float(late.max()), "mean": float(late[both].mean()),
                               "uav_max": int(np.argmax(late))} if both.any() else None),
           "not_arrived": int(np.isinf(flown_at).sum()),
           "t_arrive_s": ref.t_arrive_s}
    if np.isfinite(ref.t_arrive_s):
        out["barrier_before_threat"] = bool(barrier <= ref.t_arrive_s)
        out["barrier_slack_s"] = float(ref.t_arrive_s - barrier)
    return out


def reference_separation(ref) -> dict:
    """The reference's own continuous-time least pair distance (piecewise linear at the
    plan's step) and its margin over ``d_safe``: what a vehicle may use of it."""
    sep = separation(ref.positions, ref.d_safe)
    at = float(ref.t[sep["argmin_step"]]) if sep["argmin_step"] >= 0 else None
    return {"min_m": sep["min_m"], "pair": list(sep["pair"]), "at_s": at,
            "margin_over_d_safe_m": sep["min_m"] - ref.d_safe}


def tight_spots(ref, t: np.ndarray, sep: dict) -> list[dict]:
    """Where the margin was tight: the pairs of least flown distance (``separation``'s
    ``tightest``), each with its time, phase, slack over ``d_safe`` and the reference's
    distance of that pair at that time (what the vehicles' errors took of it)."""
    rows = []
    for i, j, dist, step in sep["tightest"]:
        tk = float(t[step])
        ref_pos = ref.at(np.array([tk, float(t[step + 1])]))
        planned = float(np.linalg.norm(ref_pos[:, i] - ref_pos[:, j], axis=-1).min())
        rows.append({"pair": [i, j], "min_m": dist, "at_s": tk,
                     "phase": ref.phase_names[int(_phase_of(ref, np.array([tk]))[0])],
                     "slack_m": dist - ref.d_safe, "reference_m": planned})
    return rows


def measure_trial(ref, t: np.ndarray, flown: np.ndarray, margin_m: float | None = None) -> dict:
    """Everything measured on one trial's ``flown`` ``(S + 1, n, 3)`` at ``t``; ``margin_m``:
    the tracking margin ``E`` the plan assumed (None: none), checked against the error."""
    reference = ref.at(t)
    err = tracking_errors(flown, reference)
    sep = separation(flown, ref.d_safe)
    steps = sep["per_step"]
    tag = _phase_of(ref, t[:-1])
    sep_phase = [{"phase": name, "min_separation_m": float(steps[tag == i].min())}
                 for i, name in enumerate(ref.phase_names) if (tag == i).any()]
    tot = err["total"]["max"]
    doc = {"tracking": {
        "horizontal_max_m": float(err["horizontal"]["max"].max()),
        "horizontal_p99_m": float(err["horizontal"]["p99"].max()),
        "vertical_max_m": float(err["vertical"]["max"].max()),
        "vertical_p99_m": float(err["vertical"]["p99"].max()),
        "total_max_m": float(tot.max()), "worst_uav": int(np.argmax(tot)),
        "per_uav": {k: {s: err[k][s].round(6).tolist() for s in ("max", "p99")}
                    for k in ("horizontal", "vertical")},
        "per_phase": _per_phase(ref, t, err)},
        "separation": {"d_safe_m": ref.d_safe, "min_m": sep["min_m"],
                       "at_s": float(t[sep["argmin_step"]]) if sep["argmin_step"] >= 0 else None,
                       "pair": list(sep["pair"]),
                       "pairs_below_d_safe": int(len(sep["close_pairs"])),
                       "close_pairs": sep["close_pairs"].tolist(),
                       "close_min_m": sep["close_min_m"].round(6).tolist(),
                       "per_phase": sep_phase, "tight": tight_spots(ref, t, sep)},
        "ground": {**ground_clearance(flown, reference),
                   "per_phase": [{"phase": name, "min_altitude_m": float(
                       flown[_phase_of(ref, t) == i][..., 2].min())}
                       for i, name in enumerate(ref.phase_names)
                       if (_phase_of(ref, t) == i).any()]},
        "arrival": _arrival(ref, t, flown),
        "audit": _audit(ref, t, flown)}
    if margin_m is not None:
        doc["tracking"]["margin_m"] = margin_m
        doc["tracking"]["within_margin"] = bool(tot.max() <= margin_m)
    return doc, err["series"], steps

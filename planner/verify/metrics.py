"""What :mod:`planner.verify` measures on flown trajectories (pure numpy/scipy).

All trajectories are ``(K + 1, n, 3)`` [m] sampled at ``t`` ``(K + 1,)`` [s]; between two
samples every UAV moves on a straight segment at constant speed (piecewise linear), so the
pair distances below are the exact continuous-time minima of that interpolation.
"""

from __future__ import annotations

import numpy as np

__all__ = ["tracking_errors", "separation", "segment_min_distance", "arrival_times",
           "ground_clearance"]

#: Steps per block of :func:`separation` (its k-d tree is built once per block)
BLOCK_STEPS = 50
#: pairs :func:`separation` lists as the tightest, those closer than TIGHT_REACH d_safe
TIGHT_PAIRS = 10
TIGHT_REACH = 1.5


def tracking_errors(flown: np.ndarray, ref: np.ndarray) -> dict:
    """Per-UAV tracking error of ``flown`` against ``ref`` (same shape, same times):
    ``horizontal`` ``(K + 1, n)`` (x, y distance), ``vertical`` ``(K + 1, n)`` (|dz|),
    ``total`` (3-D) and per UAV ``max`` and ``p99`` of each, in metres."""
    flown = np.asarray(flown, dtype=float)
    ref = np.asarray(ref, dtype=float)
    if flown.shape != ref.shape or flown.ndim != 3 or flown.shape[-1] != 3:
        raise ValueError(f"flown: shape {flown.shape} does not match the reference {ref.shape}")
    d = flown - ref
    series = {"horizontal": np.linalg.norm(d[..., :2], axis=-1), "vertical": np.abs(d[..., 2]),
              "total": np.linalg.norm(d, axis=-1)}
    out = {"series": series}
    for key, e in series.items():
        out[key] = {"max": e.max(axis=0), "p99": np.percentile(e, 99, axis=0)}
    return out


def segment_min_distance(a0, a1, b0, b1) -> np.ndarray:
    """Least distance of two points moving linearly from ``a0`` to ``a1`` and ``b0`` to
    ``b1`` over the same interval (arrays ``(..., 3)``): ``min_s |r0 + s dr|``, ``s`` in
    [0, 1]."""
    r0 = np.asarray(a0, float) - np.asarray(b0, float)
    dr = (np.asarray(a1, float) - np.asarray(b1, float)) - r0
    dd = np.einsum("...k,...k->...", dr, dr)
    safe = np.where(dd > 0, dd, 1.0)
    s = np.where(dd > 0, np.clip(-np.einsum("...k,...k->...", r0, dr) / safe, 0.0, 1.0), 0.0)
    return np.linalg.norm(r0 + s[..., None] * dr, axis=-1)


def _block_pairs(seg: np.ndarray, d_safe: float) -> np.ndarray:
    """Pairs ``(P, 2)`` that can hold a block's least distance or come closer than
    ``d_safe`` in it: the k-d tree of the UAVs' mean positions, within the nearest two
    means + 4 r (r: the farthest any UAV strays from its mean) or d_safe + 2 r."""
    from scipy.spatial import cKDTree

    centre = seg.mean(axis=0)
    r = float(np.linalg.norm(seg - centre[None], axis=-1).max())
    tree = cKDTree(centre)
    nearest = float(tree.query(centre, k=2)[0][:, 1].min())
    return tree.query_pairs(max(nearest + 4 * r, d_safe + 2 * r) + 1e-9, output_type="ndarray")


def separation(traj: np.ndarray, d_safe: float, *, block: int = BLOCK_STEPS,
               tight: int = TIGHT_PAIRS) -> dict:
    """Continuous-time pair separation of ``traj`` ``(K + 1, n, 3)``.

    Returns ``per_step`` ``(K,)`` (least pair distance during each step), ``min_m``,
    ``argmin_step`` and ``pair`` (the closest pair), ``close_pairs`` ``(P, 2)`` (every pair
    that came closer than ``d_safe`` at some time) and ``close_min_m`` (their least
    distances), ``tightest`` (up to ``tight`` pairs of least distance, closest first, as
    ``(i, j, least distance, step)``: every pair that came closer than ``TIGHT_REACH d_safe``,
    and the closest pair in any case; each distance exact). No loop over pairs: each block of
    ``block`` steps takes its candidate pairs from one k-d tree (:func:`_block_pairs`, every
    pair that comes within ``TIGHT_REACH d_safe`` in it among them) and evaluates them on all
    its steps at once."""
    traj = np.asarray(traj, dtype=float)
    k, n = traj.shape[0] - 1, traj.shape[1]
    per_step = np.full(max(k, 0), np.inf)
    close: dict[tuple[int, int], float] = {}
    best = (np.inf, -1, (-1, -1))
    pair_min, pair_step = np.full(n * n, np.inf), np.full(n * n, -1)
    if n < 2 or k < 1:
        return {"per_step": per_step, "min_m": np.inf, "argmin_step": -1, "pair": (-1, -1),
                "close_pairs": np.zeros((0, 2), int), "close_min_m": np.zeros(0),
                "tightest": []}
    for s0 in range(0, k, block):  # blocks of steps, not pairs
        seg = traj[s0:min(k, s0 + block) + 1]
        pairs = _block_pairs(seg, TIGHT_REACH * d_safe)
        if not len(pairs):
            continue
        i, j = pairs[:, 0], pairs[:, 1]
        d = segment_min_distance(seg[:-1, i], seg[1:, i], seg[:-1, j], seg[1:, j])  # (b, P)
        per_step[s0:s0 + len(d)] = d.min(axis=1)
        flat = int(np.argmin(d))
        if d.flat[flat] < best[0]:
            st, p = divmod(flat, d.shape[1])
            best = (float(d.flat[flat]), s0 + st, (int(i[p]), int(j[p])))
        low = d.min(axis=0)
        key, better = i * n + j, low < pair_min[i * n + j]
        pair_min[key[better]] = low[better]
        pair_step[key[better]] = s0 + d.argmin(axis=0)[better]
        for p in np.flatnonzero(low < d_safe):  # only the (rare) pairs below d_safe
            key = (int(i[p]), int(j[p]))
            close[key] = min(close.get(key, np.inf), float(low[p]))
    keys = sorted(close)
    return {"per_step": per_step, "min_m": best[0], "argmin_step": best[1], "pair": best[2],
            "close_pairs": np.array(keys, dtype=int).reshape(-1, 2),
            "close_min_m": np.array([close[q] for q in keys]),
            "tightest": _tightest(pair_min, pair_step, n, tight, TIGHT_REACH * d_safe)}


def _tightest(pair_min: np.ndarray, pair_step: np.ndarray, n: int, count: int,
              reach: float) -> list:
    """Up to ``count`` pairs of least distance, ``(i, j, least distance, step)`` each, closest
    first: those closer than ``reach`` (their minima are exact: every block in which they
    come that close holds them) and the closest pair in any case."""
    order = np.argsort(pair_min, kind="stable")[:count]
    order = order[:max(1, int(np.sum(pair_min[order] < reach)))]
    order = order[np.isfinite(pair_min[order])]
    return [(int(q // n), int(q % n), float(pair_min[q]), int(pair_step[q])) for q in order]


def arrival_times(traj: np.ndarray, t: np.ndarray, goals: np.ndarray, tol: float,
                  window: tuple[int, int]) -> np.ndarray:
    """``(n,)`` [s] the first time in samples ``window = (first, last)`` from which each UAV
    stays within ``tol`` of its goal ``goals`` ``(n, 3)`` until ``last``; ``inf`` if it is
    not there at ``last``."""
    first, last = window
    d = np.linalg.norm(np.asarray(traj)[first:last + 1] - np.asarray(goals)[None], axis=-1)
    outside = d > tol
    out = np.full(d.shape[1], np.inf)
    ok = ~outside[-1]
    rev = outside[::-1]  # the last sample outside, counted from the end
    last_out = np.where(rev.any(axis=0), len(d) - 1 - np.argmax(rev, axis=0), -1)
    out[ok] = np.asarray(t)[first + last_out[ok] + 1]
    return out


def ground_clearance(traj: np.ndarray, ref: np.ndarray) -> dict:
    """Ground clearance: the lowest flown altitude while the reference is airborne
    (``ref z > 0``), that UAV and its reference altitude there, and the lowest flown
    altitude overall (below 0: under the pad)."""
    z, zr = np.asarray(traj)[..., 2], np.asarray(ref)[..., 2]
    air = zr > 1e-9
    zz = np.where(air, z, np.inf)
    flat = int(np.argmin(zz)) if air.any() else 0
    step, uav = divmod(flat, z.shape[1])
    return {"min_airborne_altitude_m": float(zz.flat[flat]) if air.any() else float("nan"),
            "at_step": step, "uav": uav, "reference_altitude_m": float(zr[step, uav]),
            "min_altitude_m": float(z.min()),
            "max_below_reference_m": float(np.max(zr - z))}

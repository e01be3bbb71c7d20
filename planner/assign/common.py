"""What every assignment solver shares: the input checks, the dense-or-sparse choice of the
bounds (:data:`DENSE_MAX_PAIRS`) and the k-nearest query of a k-d tree."""

from __future__ import annotations

import numpy as np

__all__ = ["DENSE_MAX_PAIRS", "SPARSE_K", "check_assignment", "check_whole", "cost_matrix",
           "nearest_k", "point_array", "starts_and_slots", "use_sparse"]


def cost_matrix(name: str, cost) -> np.ndarray:
    """Validate an ``(n, m)`` finite cost matrix with ``1 <= n <= m``."""
    try:
        c = np.asarray(cost, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric (n, m) array") from None
    if c.ndim != 2:
        raise ValueError(f"{name} must be a 2-D (n, m) array, got shape {c.shape}")
    n, m = c.shape
    if n == 0:
        raise ValueError(f"{name} must have at least one row (UAV), got shape {c.shape}")
    if n > m:
        raise ValueError(f"{name} has more rows (UAVs, {n}) than columns (slots, {m}): "
                         "every UAV needs a distinct slot")
    if not np.all(np.isfinite(c)):
        raise ValueError(f"{name} contains NaN or inf")
    return c


def point_array(name: str, value) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric (n, d) array") from None
    if p.ndim != 2 or p.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty (n, d) array, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} contains NaN or inf")
    return p


def check_assignment(assignment, n: int, m: int) -> np.ndarray:
    """Return ``assignment`` as an ``(n,)`` int array after checking it is injective into
    ``range(m)``; ``ValueError`` naming ``assignment`` otherwise."""
    a = np.asarray(assignment)
    if a.shape != (n,) or not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"assignment must be an ({n},) int array, got {a.dtype} {a.shape}")
    if np.any(a < 0) or np.any(a >= m):
        raise ValueError(f"assignment entries must lie in [0, {m})")
    if len(np.unique(a)) != n:
        raise ValueError("assignment must give every UAV a distinct slot")
    return a.astype(np.int64)


# ------------------------------------------------------------ sparse candidate graphs (N >> 1000)
#: Above this many UAV-slot pairs (``n * m``, n = 5000) the ``"auto"`` method of the makespan
#: and coverage-time bounds uses the sparse candidate graph (:class:`LevelGraph`), where the
#: dense path's ``(n, m)`` float and int matrices pass 400 MB. At or below it the dense path
#: runs, unchanged, so results for every existing N are bit-identical. Measured on the
#: scaled engagement (hex slots, one loaded core): rest makespan dense 0.51 s / sparse 0.45 s
#: at n = 1000, sparse 46 s at n = 3000 (the certificate then lists ~1e6 pairs), so the
#: sparse path is the memory-safe one, not yet the fast one. Dense ``linear_sum_assignment``
#: takes 0.36 s at n = 1000, 16 s at 3000, 239 s at 10 000 (0.9 GB); the sparse
#: sum-of-squares solver (:func:`min_sum_squares_assignment_sparse`) is called explicitly,
#: and ``"auto"`` of :func:`min_sum_squares_assignment` prefers the multiscale one
#: (:data:`MULTISCALE_FROM_N`).
DENSE_MAX_PAIRS = 25_000_000
#: Nearest slots per UAV in the first candidate graph (the sparse solver, :class:`LevelGraph`).
SPARSE_K = 16


def _method(method: str) -> str:
    if method not in ("auto", "dense", "sparse"):
        raise ValueError(f"method must be 'auto', 'dense' or 'sparse', got {method!r}")
    return method


def use_sparse(method: str, n: int, m: int) -> bool:
    return _method(method) == "sparse" or (method == "auto" and n * m > DENSE_MAX_PAIRS)


def nearest_k(tree, starts: np.ndarray, k: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """``(dist, idx)`` ``(n, k)`` of the ``k`` nearest slots of every start (``k <= m``)."""
    d, j = tree.query(starts, k=k)
    return d.reshape(len(starts), k), j.reshape(len(starts), k).astype(np.int64)


def starts_and_slots(starts, slots) -> tuple[np.ndarray, np.ndarray, int, int]:
    """The checked inputs of the sparse solvers and bounds: ``(p, q, n, m)`` with ``n <= m``
    UAVs and slots of one dimension."""
    p = point_array("starts", starts)
    q = point_array("slots", slots)
    if p.shape[1] != q.shape[1]:
        raise ValueError(f"starts and slots must have the same dimension, got {p.shape[1]} "
                         f"and {q.shape[1]}")
    n, m = len(p), len(q)
    if m < n:
        raise ValueError(f"slots ({m}) must number at least the UAVs ({n})")
    return p, q, n, m


def check_whole(name: str, value, minimum: int) -> None:
    """Refuse ``value`` unless it is a whole number ``>= minimum`` (bools refused)."""
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")

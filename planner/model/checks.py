"""The project's one set of input validators.

Every public function and dataclass of the project checks its inputs with these, so a bad
value fails at once with a ``ValueError`` that names the parameter, instead of a traceback
from deep inside numpy or a NaN that travels on. Types are strict: a count is an ``int``
(numpy integers included, ``bool`` and ``3.0`` not), a length is a finite real (``'15'``
and ``True`` are not numbers here).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "count",
    "real",
    "positive",
    "bounded",
    "in_range",
    "finite_array",
    "vec3",
    "generator",
    "seed",
    "choice",
    "flag",
    "sigma",
    "SIGMA_MIN_RATIO",
    "SIGMA_MAX_RATIO",
    "separated_points",
]

#: ``sigma / R_s`` below this: one disk at ``T1`` holds almost all the crossing-point mass and
#: the capture objective's series (planner.layouts.series) loses its accuracy.
SIGMA_MIN_RATIO = 0.04
#: ``sigma / R_s`` above this: no layout captures more than ``N R_s^2 / (2 sigma^2)``
#: (< 5e-7 N), the capture objective is numerically flat and its optimum drifts arbitrarily far.
SIGMA_MAX_RATIO = 1000.0


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def count(name: str, value, *, minimum: int = 1, maximum: int | None = None) -> int:
    """``value`` as an ``int`` in ``[minimum, maximum]``; ``ValueError`` naming ``name``."""
    if not _is_int(value):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {v}")
    if maximum is not None and v > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {v}")
    return v


def seed(name: str, value) -> int:
    """A root seed: an integer ``>= 0``."""
    return count(name, value, minimum=0)


def real(name: str, value) -> float:
    """``value`` as a finite ``float``; ``bool``, strings and NaN/inf are rejected."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond float64 (10**400)
        v = math.inf
    if not math.isfinite(v):
        shown = repr(value) if len(repr(value)) < 40 else f"{repr(value)[:12]}... (beyond float64)"
        raise ValueError(f"{name} must be finite, got {shown}")
    return v


def positive(name: str, value, *, allow_zero: bool = False) -> float:
    """A finite real ``> 0`` (``>= 0`` with ``allow_zero``)."""
    v = real(name, value)
    if v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return v + 0.0  # -0.0 is 0.0 (a hold of -0.0 s is printed as one of 0 s)


def bounded(name: str, value, high: float, *, allow_zero: bool = False) -> float:
    """A finite real ``> 0`` (``>= 0`` with ``allow_zero``) and at most ``high``."""
    return in_range(name, value, 0.0, high, low_open=not allow_zero) + 0.0


def in_range(name: str, value, low: float, high: float, *, low_open: bool = False,
             high_open: bool = False, unit: str = "") -> float:
    """A finite real in the interval from ``low`` to ``high`` (ends open as asked; ``unit``
    follows the interval in the message)."""
    v = real(name, value)
    below = v <= low if low_open else v < low
    above = v >= high if high_open else v > high
    if below or above:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise ValueError(f"{name} must lie in {interval}{' ' + unit if unit else ''}, "
                         f"got {value!r}")
    return v


def finite_array(name: str, value, shape_tail: tuple[int, ...] | None = None) -> np.ndarray:
    """``value`` as a float64 array with trailing shape ``shape_tail``, no NaN or inf."""
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be numeric, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except OverflowError:  # an int beyond float64
        raise ValueError(f"{name} must be finite, got a number beyond float64") from None
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, got {value!r}") from None
    if shape_tail is not None and (arr.ndim < len(shape_tail)
                                   or arr.shape[arr.ndim - len(shape_tail):] != shape_tail):
        raise ValueError(f"{name} must have trailing shape {shape_tail}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def vec3(name: str, value) -> tuple[float, float, float]:
    """A finite 3-vector as a tuple of floats."""
    arr = finite_array(name, value)
    if arr.shape != (3,):
        raise ValueError(f"{name} must be a 3-vector, got shape {arr.shape}")
    return tuple(float(x) for x in arr)


def generator(name: str, value) -> np.random.Generator:
    """A ``numpy.random.Generator`` (the only source of randomness in the project)."""
    if not isinstance(value, np.random.Generator):
        raise ValueError(f"{name} must be a numpy.random.Generator, got {type(value).__name__}")
    return value


def choice(name: str, value, enum_type):
    """``value`` as a member of ``enum_type`` (a member or its value); lists the choices."""
    if isinstance(value, enum_type):
        return value
    try:
        return enum_type(value)
    except ValueError:
        names = ", ".join(str(m.value) for m in enum_type)
        raise ValueError(f"{name} must be one of {names}; got {value!r}") from None


def flag(name: str, value) -> bool:
    """A ``bool`` (numpy's included); ``0``, ``1``, ``'yes'`` and ``None`` are not flags."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def sigma(name: str, value, safety_radius: float) -> float:
    """The crossing-point spread ``sigma`` [m], in ``[SIGMA_MIN_RATIO, SIGMA_MAX_RATIO] R_s``.

    Below the range a single disk at ``T1`` already holds almost all the mass (and the
    capture series is inaccurate); above it every layout's capture probability is below
    ``N R_s^2 / (2 sigma^2)``, so the capture objective is flat and says nothing.
    """
    v = positive(name, value)
    low, high = SIGMA_MIN_RATIO * safety_radius, SIGMA_MAX_RATIO * safety_radius
    if v < low:
        raise ValueError(f"{name} must be >= {SIGMA_MIN_RATIO:g} R_s = {low:g} m, got {value!r}: "
                         "a single disk at T1 then holds almost all the crossing points")
    if v > high:
        raise ValueError(f"{name} must be <= {SIGMA_MAX_RATIO:g} R_s = {high:g} m, got "
                         f"{value!r}: every layout then captures almost nothing and the "
                         "capture objective is flat")
    return v


def separated_points(name: str, points, min_distance: float, *,
                     rel_tol: float = 1e-6) -> np.ndarray:
    """``points`` ``(m, d)`` no two of which are closer than ``min_distance (1 - rel_tol)``
    (a k-d tree, ``O(m log m)``, no ``m x m`` matrix); ``ValueError`` naming ``name`` and the
    closest pair otherwise."""
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=float)
    if len(pts) < 2 or min_distance <= 0:
        return pts
    limit = min_distance * (1 - rel_tol)
    pairs = cKDTree(pts).query_pairs(limit, output_type="ndarray")
    if len(pairs):
        d = np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1)
        k = int(np.argmin(d))
        i, j = (int(x) for x in pairs[k])
        raise ValueError(f"{name}: points {i} and {j} are {d[k]:.6g} m apart, closer than "
                         f"{min_distance:g} m (slots must be at least 2 R_s apart)")
    return pts

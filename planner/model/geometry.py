"""Coverage geometry on the intercept plane (docs/model.md §6, §8).

Everything here takes plane coordinates ``(..., n, 2)`` [m] around ``T1``:

- union area of the coverage disks of radius ``R_s`` (shapely, buffered points);
- the Voronoi reference ``N * 2 sqrt(3) R_s^2`` (N regular hexagons of apothem ``R_s``,
  paper §3.2), and the packing ceiling ``pi / (2 sqrt 3) = 90.69 %`` for disjoint disks;
- the exact probability that a Gaussian crossing point ``Normal(0, sigma^2 I)`` falls in one
  disk (noncentral chi-square CDF) and in the union of disjoint disks;
- the enclosing radius ``R_s + max_i |s_i|`` (container radius of the packing).
"""

from __future__ import annotations

import math

import numpy as np
import shapely

__all__ = [
    "HEX_DENSITY",
    "QUAD_SEGS",
    "AREA_CORRECTION",
    "disk_polygons",
    "union_area",
    "disk_polygon_resolution",
    "voronoi_reference",
    "coverage_pct",
    "disk_capture_prob",
    "capture_prob",
    "enclosing_radius",
    "min_pair_distance",
    "least_pair_distances",
]

#: Density of the hexagonal disk packing, ``pi / (2 sqrt 3)`` (Lagrange/Thue): the ceiling of
#: disjoint-disk coverage of the Voronoi reference.
HEX_DENSITY = math.pi / (2.0 * math.sqrt(3.0))


def disk_polygon_resolution(rel_error: float = 1e-4) -> int:
    """Segments per quarter circle so an inscribed polygon's area is within ``rel_error``.

    A regular ``m``-gon inscribed in a circle has area ratio ``sin(2 pi/m) m / (2 pi)``,
    i.e. a relative error ``~ (2 pi / m)^2 / 6``; shapely uses ``m = 4 * quad_segs``.
    """
    m = math.sqrt((2 * math.pi) ** 2 / (6 * rel_error))
    return max(8, int(math.ceil(m / 4)))


#: Segments per quarter circle of every polygonal disk of the project (0.01 % area error
#: before correction, well inside the 0.1 % requirement).
QUAD_SEGS = disk_polygon_resolution(1e-4)
_M = 4 * QUAD_SEGS
#: An inscribed polygon underestimates a disk's area by the same factor everywhere, so
#: polygonal areas are rescaled by this exact/inscribed ratio (exact for disjoint disks).
AREA_CORRECTION = 2 * math.pi / (_M * math.sin(2 * math.pi / _M))


def disk_polygons(points, radius: float) -> np.ndarray:
    """Shapely polygons of the disks of ``radius`` about ``points`` ``(n, 2)``; multiply
    their areas by :data:`AREA_CORRECTION`."""
    return shapely.buffer(shapely.points(np.asarray(points, dtype=float)), radius,
                          quad_segs=QUAD_SEGS)


#: up to this many points (of at most 3 coordinates) :func:`nearest_neighbour_distance` takes
#: all pairs in numpy instead of a k-d tree, so a small swarm's metrics never import
#: scipy.spatial; the same arithmetic as the tree's (the squared differences summed from 0 in
#: coordinate order, then the square root), so the same distances bit for bit
DENSE_NEAREST_MAX = 256


def _pair_squares(p: np.ndarray) -> np.ndarray:
    """``(..., n, n)`` squared distances of the points ``(..., n, d)``: squared coordinate
    differences summed in coordinate order (the one arithmetic both dense paths share)."""
    s = np.zeros(p.shape[:-1] + (p.shape[-2],))
    for a in range(p.shape[-1]):
        d = p[..., :, None, a] - p[..., None, :, a]
        s += d * d
    return s


def nearest_neighbour_distance(points) -> np.ndarray:
    """Distance [m] from each of ``points`` ``(n, d)``, ``n >= 2``, to its nearest other point
    (k-d tree: no ``n x n`` matrix, so it serves 10 000 points as well as 10; up to
    :data:`DENSE_NEAREST_MAX` points in 1-3 dimensions, all pairs)."""
    p = np.asarray(points, dtype=float)
    if p.ndim == 2 and len(p) <= DENSE_NEAREST_MAX and 1 <= p.shape[1] <= 3:
        s = _pair_squares(p)
        np.fill_diagonal(s, np.inf)
        return np.sqrt(s.min(axis=1))
    from scipy.spatial import cKDTree

    return cKDTree(p).query(p, k=2)[0][:, 1]


def union_area(points, radius: float) -> float | np.ndarray:
    """Area of the union of disks of ``radius`` [m] centred at ``points`` ``(..., n, 2)`` [m].

    Returns a float for ``(n, 2)`` input and an array of shape ``(...)`` for batched input.
    Rows containing NaN are ignored (a convenient mask for "not deployed"). Disjoint disks
    (all centres ``>= 2 radius`` apart) get the exact ``n pi r^2``; otherwise the shapely union
    of polygonal disks, relative error below 1e-4.
    """
    pts = np.asarray(points, dtype=float)
    if pts.shape[-1] != 2:
        raise ValueError(f"points must have shape (..., n, 2), got {pts.shape}")
    if radius <= 0 or not math.isfinite(radius):
        raise ValueError(f"radius must be finite and > 0, got {radius}")
    batch_shape = pts.shape[:-2]
    flat = pts.reshape(-1, pts.shape[-2], 2)
    ok = np.all(np.isfinite(flat), axis=2)
    count = ok.sum(axis=1)
    disjoint = (count <= 1) | (least_pair_distances(flat, ok) >= 2 * radius)
    out = count * math.pi * radius**2  # disjoint disks: exact (0 for no disk)
    rows = np.flatnonzero(~disjoint)
    if len(rows):  # one shapely union per row, all rows in one call
        disks = np.full((len(rows), flat.shape[1]), None, dtype=object)
        sel = ok[rows]
        disks[sel] = disk_polygons(flat[rows][sel], radius)
        out[rows] = shapely.area(shapely.union_all(disks, axis=1)) * AREA_CORRECTION
    return float(out[0]) if not batch_shape else out.reshape(batch_shape)


#: Most float64 entries (rows x n x n) :func:`least_pair_distances` takes all pairs of every
#: row at once (32 MiB); past it, row by row
_ALL_PAIRS_MAX = 1 << 22


def least_pair_distances(points, mask=None) -> np.ndarray:
    """``(rows,)``: the least distance between two of the points ``(rows, n, d)`` of each row
    that ``mask`` ``(rows, n)`` keeps (default: the finite ones); ``inf`` for fewer than two.
    The same distances as :func:`nearest_neighbour_distance` row by row (squared
    differences summed in coordinate order, then the square root)."""
    p = np.asarray(points, dtype=float)
    keep = np.all(np.isfinite(p), axis=2) if mask is None else np.asarray(mask, dtype=bool)
    rows, n = keep.shape
    out = np.full(rows, np.inf)
    if n < 2:
        return out
    if n > DENSE_NEAREST_MAX or rows * n * n > _ALL_PAIRS_MAX:
        for b in np.flatnonzero(keep.sum(axis=1) >= 2):  # k-d trees: no (n, n) array
            out[b] = nearest_neighbour_distance(p[b][keep[b]]).min()
        return out
    s = _pair_squares(p)
    pair = keep[:, :, None] & keep[:, None, :] & ~np.eye(n, dtype=bool)
    return np.sqrt(np.where(pair, s, np.inf).min(axis=(1, 2)))


def voronoi_reference(n, radius: float):
    """Voronoi reference area ``n * 2 sqrt(3) R_s^2`` [m^2] (paper §3.2, docs/model.md §6)."""
    ref = np.asarray(n, dtype=float) * 2.0 * math.sqrt(3.0) * radius**2
    return float(ref) if ref.ndim == 0 else ref


def coverage_pct(area, n, radius: float):
    """Defense area as a percentage of the Voronoi reference."""
    return 100.0 * np.asarray(area) / voronoi_reference(n, radius)


def disk_capture_prob(centres, radius: float, sigma: float) -> np.ndarray:
    """Probability that ``X ~ Normal(0, sigma^2 I_2)`` lies in the disk of ``radius``
    centred at each of ``centres`` ``(..., 2)``.

    ``|X - s|^2 / sigma^2`` is noncentral chi-square with 2 degrees of freedom and
    noncentrality ``|s|^2 / sigma^2``, so the mass is ``ncx2.cdf(R^2/sigma^2, 2, |s|^2/sigma^2)``
    (the central chi-square for ``s = 0``).
    """
    from scipy import stats

    c = np.asarray(centres, dtype=float)
    lam = np.sum(c**2, axis=-1) / sigma**2
    x = radius**2 / sigma**2
    central = stats.chi2.cdf(x, 2)
    with np.errstate(all="ignore"):
        nc = stats.ncx2.cdf(x, 2, np.where(lam > 0, lam, 1.0))
    return np.where(lam > 0, nc, central)


def capture_prob(centres, radius: float, sigma: float) -> float:
    """Probability that the Gaussian crossing point falls in the union of the disks.

    Exact (sum of disk masses) when the disks are disjoint, which every layout of the
    planner guarantees (separation ``>= 2 R_s``); raises ``ValueError`` otherwise.
    """
    c = np.asarray(centres, dtype=float)
    if sigma <= 0 or not math.isfinite(sigma):
        raise ValueError(f"sigma must be finite and > 0, got {sigma}")
    if len(c) >= 2 and min_pair_distance(c) < 2 * radius - 1e-6:
        raise ValueError("capture_prob is exact only for disjoint disks (separation >= 2 R_s)")
    return float(np.sum(disk_capture_prob(c, radius, sigma)))


def enclosing_radius(centres, radius: float) -> float:
    """Radius of the smallest circle about ``T1`` holding every disk: ``R_s + max |s_i|``."""
    c = np.asarray(centres, dtype=float)
    return float(radius + np.max(np.linalg.norm(c, axis=-1))) if len(c) else 0.0


def min_pair_distance(points) -> float:
    """Smallest pairwise distance of ``points`` ``(n, d)``; ``inf`` for fewer than two."""
    p = np.asarray(points, dtype=float)
    return float(nearest_neighbour_distance(p).min()) if len(p) >= 2 else math.inf

"""Voronoi cells of the formation on the intercept plane (paper §2.6, Figures 7–8; docs/model.md §6).

Points are plane coordinates ``(n, 2)`` float, m, around the anchor ``T1`` (the origin); each
UAV covers a disk of radius ``R_s`` (default 2 m).

Formulation
-----------
The Voronoi cell of UAV ``i`` is ``V_i = {x : |x - p_i| <= |x - p_j| for all j}``, clipped to a
caller-chosen region ``Omega`` (paper Fig. 7a: the UAV that owns a threat is the one whose cell
holds it). Per UAV (paper Fig. 7b)

- ``cell_area_i = |V_i ∩ Omega|``,
- ``disk_in_cell_i = |D(p_i, R_s) ∩ V_i ∩ Omega|``, the part of the coverage disk the UAV owns,
- ``overlap_i = pi R_s^2 - disk_in_cell_i``, the part of its disk lying in other cells (or
  outside ``Omega``): coverage spent on ground another UAV already owns,
- ``efficiency_i = disk_in_cell_i / cell_area_i``.

The hexagonal reference (paper Fig. 8a, docs/model.md §6) is the hexagonal lattice of spacing ``2 R_s``:
its cells are regular hexagons of apothem ``R_s`` and area ``2 sqrt(3) R_s^2``
(:func:`planner.model.geometry.voronoi_reference` of one UAV), each holding its whole disk, so the
reference efficiency is ``pi R_s^2 / (2 sqrt(3) R_s^2) =`` :data:`planner.model.geometry.HEX_DENSITY`
``= 90.69 %``.

Construction
------------
:func:`bounded_cells` calls :class:`scipy.spatial.Voronoi` on the points plus four far-away
"box" points at the corners of a square of half-side ``10 B`` about the centre ``c`` of the
scene, where ``B`` is the radius of a ball about ``c`` holding the points and ``Omega``. The
augmented set is never collinear (so qhull succeeds for ``n = 1``, ``n = 2`` and collinear
points, with no random jitter) and every original cell becomes bounded. The clipping is exact:
for ``x`` in ``Omega`` the nearest original point is within ``2 B`` while every box point is
farther than ``(10 sqrt 2 - 1) B``, so the box points never own any of ``Omega``. If qhull still
fails or merges near-duplicate points, an exact half-plane intersection (shapely) is used
instead.

Disk areas use polygonal disks at the resolution of :func:`planner.model.geometry.union_area` and the
same exact/inscribed area correction, so a disk lying wholly inside its cell counts exactly
``pi R_s^2``; a clipped disk's ``disk_in_cell`` and ``overlap`` are within ``1e-4 pi R_s^2``
absolute of the exact values (measured: 1.6e-5 for two disks cut by their bisector).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.spatial import QhullError, Voronoi

from planner.layouts.lattice import hex_points
from planner.model.geometry import (AREA_CORRECTION, HEX_DENSITY, QUAD_SEGS, disk_polygons,
                                    min_pair_distance, voronoi_reference)

__all__ = ["HEX_DENSITY", "CellStats", "bounded_cells", "hull_region", "disk_region",
           "cell_stats", "hex_patch", "hex_cell_area"]

#: Box points sit at ``c ± _BOX_FACTOR * B`` per axis; any factor > 3/sqrt(2) is exact.
_BOX_FACTOR = 10.0
_EMPTY = shapely.Polygon()


# ----------------------------------------------------------------------------- validation
def _check_points(points) -> np.ndarray:
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"points must be a numeric array of shape (n, 2): {exc}") from exc
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {pts.shape}")
    if len(pts) == 0:
        raise ValueError("points must hold at least one point, got shape (0, 2)")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite (no NaN or inf)")
    if min_pair_distance(pts) == 0.0:
        raise ValueError("points must be distinct (two UAVs share a position)")
    return pts


def _check_positive(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be finite and > 0, got {value}")
    return value


def _check_region(region) -> shapely.Geometry:
    if not isinstance(region, (shapely.Polygon, shapely.MultiPolygon)):
        raise ValueError(f"region must be a shapely Polygon or MultiPolygon, got {type(region).__name__}")
    if region.is_empty or not region.is_valid or not region.area > 0:
        raise ValueError("region must be a valid, non-empty polygon of positive area")
    if not np.all(np.isfinite(region.bounds)):
        raise ValueError("region must have finite coordinates")
    return region


# ----------------------------------------------------------------------------- cells
def _scene_ball(pts: np.ndarray, region) -> tuple[np.ndarray, float]:
    """Centre ``(2,)`` [m] and radius [m] of a ball holding ``pts`` and ``region``."""
    rx0, ry0, rx1, ry1 = region.bounds
    lo = np.minimum(pts.min(axis=0), (rx0, ry0))
    hi = np.maximum(pts.max(axis=0), (rx1, ry1))
    centre = 0.5 * (lo + hi)
    return centre, max(float(np.linalg.norm(hi - centre)), 1e-12)


def _polygonal(geoms: np.ndarray) -> list:
    """Keep the areal part of each geometry: Polygon, MultiPolygon, or the empty Polygon."""
    out = []
    kinds = shapely.get_type_id(geoms)
    for g, kind in zip(geoms, kinds):
        if kind in (3, 6):  # Polygon, MultiPolygon
            out.append(g if not g.is_empty else _EMPTY)
            continue
        parts = [p for p in shapely.get_parts(g) if isinstance(p, (shapely.Polygon, shapely.MultiPolygon))]
        merged = shapely.union_all(parts) if parts else _EMPTY
        out.append(merged if merged.area > 0 else _EMPTY)
    return out


def _qhull_cells(pts: np.ndarray, region) -> list | None:
    """Cells from :class:`scipy.spatial.Voronoi` with box points; ``None`` if qhull misbehaves."""
    n = len(pts)
    centre, radius = _scene_ball(pts, region)
    box = centre + _BOX_FACTOR * radius * np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    try:
        vor = Voronoi(np.vstack([pts, box]))
    except QhullError:
        return None
    region_ids = vor.point_region[:n]
    if len(np.unique(region_ids)) < n:  # near-duplicates merged by qhull
        return None
    regions = [vor.regions[k] for k in region_ids]
    if any(len(reg) < 3 or -1 in reg for reg in regions):
        return None
    flat = np.concatenate(regions)
    owner = np.repeat(np.arange(n), [len(reg) for reg in regions])
    hulls = shapely.convex_hull(shapely.multipoints(vor.vertices[flat], indices=owner))
    return _polygonal(shapely.intersection(hulls, region))


def _halfplane_cells(pts: np.ndarray, region) -> list:
    """Exact cells as intersections of the bisector half-planes ``(x - m_ij) . (p_j - p_i) <= 0``.

    Each half-plane is a rectangle of half-width ``4 B`` from the bisector's midpoint ``m_ij``,
    which covers the part of ``region`` on ``p_i``'s side (``region`` and ``m_ij`` lie in the
    scene ball of radius ``B``). ``O(n^2)`` polygons, built and intersected vectorised.
    """
    n = len(pts)
    centre, radius = _scene_ball(pts, region)
    half = 4.0 * radius
    diff = pts[None, :, :] - pts[:, None, :]  # (n, n, 2): p_j - p_i
    dist = np.linalg.norm(diff, axis=-1)
    np.fill_diagonal(dist, 1.0)
    u = diff / dist[..., None]  # unit normal towards p_j
    t = np.stack([-u[..., 1], u[..., 0]], axis=-1)  # unit tangent of the bisector
    mid = 0.5 * (pts[None, :, :] + pts[:, None, :])
    ring = np.stack(
        [mid + half * t, mid - half * t, mid - half * t - half * u, mid + half * t - half * u], axis=-2
    )  # (n, n, 4, 2)
    whole = centre + 2.0 * half * np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    ring[np.arange(n), np.arange(n)] = whole  # p_i versus itself: no constraint
    halfplanes = shapely.polygons(ring)
    return _polygonal(shapely.intersection(shapely.intersection_all(halfplanes, axis=1), region))


def bounded_cells(points, region) -> list:
    """Voronoi cells of ``points`` clipped to ``region``.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Distinct plane positions [m], float, around ``T1``.
    region : shapely.Polygon or shapely.MultiPolygon
        Clipping region [m], e.g. :func:`hull_region` or :func:`disk_region`.

    Returns
    -------
    list of shapely.Polygon, length n
        ``cells[i] = V_i ∩ region``. A cell is a MultiPolygon only if a non-convex ``region``
        splits it, and the empty Polygon if ``region`` holds none of it. The cells partition
        ``region``; ``cells[i]`` covers ``points[i]`` whenever ``region`` does. ``n = 1`` gives
        ``region`` itself.

    Raises
    ------
    ValueError
        If ``points`` is not a finite ``(n, 2)`` array of distinct points with ``n >= 1``, or
        ``region`` is not a valid polygon of positive area.

    Notes
    -----
    Exact (no jitter) for any configuration, collinear and co-circular included; see the
    module docstring for the box-point construction and the half-plane fallback.
    """
    pts = _check_points(points)
    region = _check_region(region)
    if len(pts) == 1:
        return [region]
    cells = _qhull_cells(pts, region)
    if cells is not None:
        # Guard: each cell must cover its own generator if the region does.
        inside = shapely.covers(region, shapely.points(pts))
        scale = _scene_ball(pts, region)[1]
        ok = shapely.dwithin(np.asarray(cells, dtype=object), shapely.points(pts), 1e-9 * scale)
        if np.all(ok | ~inside):
            return cells
    return _halfplane_cells(pts, region)


# ----------------------------------------------------------------------------- regions
def hull_region(points, r: float = 2.0) -> shapely.Polygon:
    """Convex hull of the points buffered by ``r``: the hull of the union of coverage disks.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Plane positions [m].
    r : float, default 2.0
        Coverage-disk radius ``R_s`` [m].

    Returns
    -------
    shapely.Polygon
        Convex hull of the polygonal disks of radius ``r`` (resolution of
        :func:`planner.model.geometry.union_area`), so every polygonal disk of :func:`cell_stats`
        lies inside it exactly.
    """
    pts = _check_points(points)
    r = _check_positive(r, "r")
    disks = disk_polygons(pts, r)
    return shapely.convex_hull(shapely.union_all(disks))


def disk_region(radius: float, centre=(0.0, 0.0)) -> shapely.Polygon:
    """Polygonal disk of ``radius`` [m] about ``centre`` ``(2,)`` [m] (default ``T1``).

    Inscribed polygon with ``4 * disk_polygon_resolution(1e-4)`` vertices (area 1e-4 low).
    """
    radius = _check_positive(radius, "radius")
    c = np.asarray(centre, dtype=float)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ValueError(f"centre must be a finite (2,) point, got {centre!r}")
    return shapely.Point(c).buffer(radius, quad_segs=QUAD_SEGS)


# ----------------------------------------------------------------------------- statistics
@dataclass(frozen=True, eq=False)
class CellStats:
    """Per-UAV Voronoi statistics on the intercept plane (paper Fig. 7).

    Arrays are read-only, shape ``(n,)``, in the order of the input points.

    Attributes
    ----------
    cells : tuple of shapely.Polygon, length n
        ``V_i ∩ region`` [m].
    cell_area : ndarray, shape (n,)
        ``|V_i ∩ region|`` [m^2].
    disk_in_cell : ndarray, shape (n,)
        ``|D(p_i, r) ∩ V_i ∩ region|`` [m^2], area-corrected polygonal disk.
    overlap : ndarray, shape (n,)
        ``pi r^2 - disk_in_cell`` [m^2], clipped at 0: disk area outside the UAV's own
        (clipped) cell. Absolute error below ``1e-4 pi r^2`` (polygonal disk).
    efficiency : ndarray, shape (n,)
        ``disk_in_cell / cell_area`` [-]; NaN for an empty cell. The hexagonal reference is
        :data:`HEX_DENSITY`.
    radius : float
        Coverage-disk radius ``r`` [m].
    region_area : float
        ``|region|`` [m^2].
    """

    cells: tuple  # [m] shapely polygons
    cell_area: np.ndarray  # [m^2] (n,)
    disk_in_cell: np.ndarray  # [m^2] (n,)
    overlap: np.ndarray  # [m^2] (n,)
    efficiency: np.ndarray  # [-] (n,)
    radius: float  # [m] R_s
    region_area: float  # [m^2]

    def __post_init__(self):
        n = len(self.cells)
        for name in ("cell_area", "disk_in_cell", "overlap", "efficiency"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != (n,):
                raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def total_cell_area(self) -> float:
        """``sum_i cell_area_i`` [m^2] (equals ``region_area`` up to rounding)."""
        return float(np.sum(self.cell_area))

    @property
    def total_disk_in_cell(self) -> float:
        """``sum_i disk_in_cell_i`` [m^2]: the ground owned and covered (disjoint pieces)."""
        return float(np.sum(self.disk_in_cell))

    @property
    def total_overlap(self) -> float:
        """``sum_i overlap_i`` [m^2]: coverage lying outside the owner's cell."""
        return float(np.sum(self.overlap))

    @property
    def total_efficiency(self) -> float:
        """``total_disk_in_cell / total_cell_area`` [-]; compare with :data:`HEX_DENSITY`."""
        return self.total_disk_in_cell / self.total_cell_area


def cell_stats(points, r: float = 2.0, region=None) -> CellStats:
    """Cell areas, disk-in-cell and overlap areas per UAV (paper Fig. 7).

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Distinct plane positions [m].
    r : float, default 2.0
        Coverage-disk radius ``R_s`` [m].
    region : shapely.Polygon, optional
        Clipping region [m]; default :func:`hull_region` ``(points, r)``, which holds every disk.

    Returns
    -------
    CellStats
        ``disk_in_cell_i = |D(p_i, r) ∩ cells_i| * c`` with ``c`` the exact/inscribed area ratio
        of the polygonal disk (exact when the disk lies inside its cell), ``overlap_i =
        max(pi r^2 - disk_in_cell_i, 0)``, ``efficiency_i = disk_in_cell_i / cell_area_i``.

    Raises
    ------
    ValueError
        On bad ``points``, ``r`` or ``region`` (see :func:`bounded_cells`).
    """
    pts = _check_points(points)
    r = _check_positive(r, "r")
    region = hull_region(pts, r) if region is None else _check_region(region)
    cells = np.empty(len(pts), dtype=object)
    cells[:] = bounded_cells(pts, region)
    disks = disk_polygons(pts, r)
    cell_area = shapely.area(cells)
    disk_in_cell = shapely.area(shapely.intersection(disks, cells)) * AREA_CORRECTION
    disk_in_cell = np.minimum(disk_in_cell, math.pi * r**2)
    overlap = np.maximum(math.pi * r**2 - disk_in_cell, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        efficiency = np.where(cell_area > 0, disk_in_cell / np.where(cell_area > 0, cell_area, 1.0), np.nan)
    return CellStats(
        cells=tuple(cells),
        cell_area=cell_area,
        disk_in_cell=disk_in_cell,
        overlap=overlap,
        efficiency=efficiency,
        radius=r,
        region_area=float(region.area),
    )


# ----------------------------------------------------------------------------- hexagonal reference
def hex_patch(n: int, r: float = 2.0) -> np.ndarray:
    """The ``n`` points of the hexagonal lattice of spacing ``2 r`` nearest ``T1`` (paper Fig. 8a).

    The planner's ``hex`` lattice (:func:`planner.layouts.hex_points`), queue-ordered: by
    distance, ties by polar angle in ``[0, 2 pi)``; e.g. ``n = 7`` is ``T1`` and its six
    neighbours, ``n = 19`` two full hexagonal rings.

    Parameters
    ----------
    n : int
        Number of points, ``>= 1``.
    r : float, default 2.0
        Coverage-disk radius ``R_s`` [m]; neighbours are ``2 r`` apart (disks touch).

    Returns
    -------
    ndarray, shape (n, 2)
        Plane positions [m]; ``[0] = (0, 0)``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    return hex_points(int(n), 2.0 * _check_positive(r, "r"))


def hex_cell_area(r: float = 2.0) -> float:
    """Area ``2 sqrt(3) r^2`` [m^2] of the regular hexagon of apothem ``r`` [m] (docs/model.md §6)."""
    return voronoi_reference(1, _check_positive(r, "r"))

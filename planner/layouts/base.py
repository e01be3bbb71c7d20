"""What every layout method returns (docs/model.md §8): the method names, the frozen
:class:`Layout`, its metrics, and the plane helpers the methods share (queue order, the
minimum-altitude half-plane)."""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field

import numpy as np

from planner.model.geometry import (capture_prob, coverage_pct, enclosing_radius,
                                    min_pair_distance, union_area)
from planner.model.scenario import Scenario

__all__ = ["Method", "Layout", "LayoutMetrics", "LayoutInfeasible", "queue_order",
           "altitude_halfplane", "admissible"]


class Method(enum.Enum):
    """Layout methods of the planner."""

    GRID = "grid"  # paper's polar-grid greedy slots, static
    HEX = "hex"  # hexagonal lattice nearest T1
    COMPACT = "compact"  # NLP: minimum enclosing radius (circle packing)
    CAPTURE = "capture"  # NLP: maximum Gaussian capture probability


class LayoutInfeasible(ValueError):
    """The method cannot place ``n`` slots under its rules (e.g. the grid is full)."""


@dataclass(frozen=True)
class Layout:
    """A barrier layout: ``n`` slots and how they were found.

    Attributes
    ----------
    method : Method
    slots_plane : (n, 2) float, m — plane coordinates around ``T1``, queue order
    slots_world : (n, 3) float, m
    status : str — solver status (``"exact"`` for the lattice methods)
    iterations : int — solver iterations (0 for the lattice methods)
    solve_s : float, s — wall time of the computation
    notes : tuple of str — anything a user should know (dropped slots, binding altitude)
    """

    method: Method
    slots_plane: np.ndarray
    slots_world: np.ndarray
    status: str = "exact"
    iterations: int = 0
    solve_s: float = 0.0
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def n(self) -> int:
        return len(self.slots_plane)

    def metrics(self, scenario: Scenario, sigma: float) -> "LayoutMetrics":
        """Area, coverage, radius, capture probability and spacing of the layout."""
        r = scenario.safety_radius
        s = self.slots_plane
        area = union_area(s, r)
        mpd = min_pair_distance(s)
        return LayoutMetrics(
            union_area_m2=area, coverage_pct=float(coverage_pct(area, self.n, r)),
            enclosing_radius_m=enclosing_radius(s, r),
            mean_distance_m=float(np.mean(np.linalg.norm(s, axis=1))),
            capture_prob=capture_prob(s, r, sigma),
            min_pair_distance_m=None if math.isinf(mpd) else mpd,
            min_altitude_m=float(scenario.altitude(s).min()))

    def to_dict(self) -> dict:
        """JSON-ready description (slots in plane and world coordinates, solver record)."""
        return {"method": self.method.value, "slots_plane": self.slots_plane.tolist(),
                "slots_world": self.slots_world.tolist(), "status": self.status,
                "iterations": self.iterations, "solve_s": self.solve_s,
                "notes": list(self.notes)}

    @classmethod
    def from_dict(cls, d: dict, scenario: Scenario) -> "Layout":
        """Inverse of :meth:`to_dict`, every key checked (``ValueError`` naming it): the slots
        at least ``2 R_s`` apart and at or above ``min_altitude`` (:func:`admissible`), the
        world slots recomputed from ``scenario`` (a saved ``slots_world`` must be them)."""
        from planner.model import checks

        if not isinstance(d, dict):
            raise ValueError(f"layout must be a mapping, got {type(d).__name__}")
        unknown = sorted(set(d) - _LAYOUT_KEYS)
        if unknown:
            raise ValueError(f"layout: unknown key {unknown[0]!r} (keys: "
                             f"{', '.join(sorted(_LAYOUT_KEYS))})")
        method = checks.choice("layout method", d.get("method"), Method)
        plane = checks.finite_array("slots_plane", d.get("slots_plane"), (2,))
        if plane.ndim != 2 or len(plane) == 0:
            raise ValueError(f"slots_plane must be a non-empty (n, 2) array, got {plane.shape}")
        from planner.model.admissible import COORD_MAX_M

        if np.max(np.abs(plane)) > COORD_MAX_M:
            raise ValueError(f"slots_plane: a slot lies over {COORD_MAX_M:g} m from T1")
        checks.separated_points("slots_plane (an infeasible layout)", plane,
                                2.0 * scenario.safety_radius, rel_tol=1e-9)
        world = scenario.to_world(plane)
        low = ~admissible(scenario, plane)
        if low.any():
            k = int(np.argmax(low))
            raise ValueError(f"slots_plane: slot {k} is at altitude {world[k, 2]:.6g} m, below "
                             f"min_altitude = {scenario.min_altitude:g} m")
        _check_saved_world(d.get("slots_world"), world)
        status, notes = d.get("status", ""), d.get("notes", [])
        if not isinstance(status, str):
            raise ValueError(f"layout status must be a string, got {status!r}")
        if not isinstance(notes, list) or not all(isinstance(x, str) for x in notes):
            raise ValueError(f"layout notes must be a list of strings, got {notes!r}")
        return cls(method, plane, world, status=status,
                   iterations=checks.count("layout iterations", d.get("iterations", 0),
                                           minimum=0),
                   solve_s=checks.positive("layout solve_s", d.get("solve_s", 0.0),
                                           allow_zero=True),
                   notes=tuple(notes))


#: The keys of :meth:`Layout.to_dict`.
_LAYOUT_KEYS = frozenset({"method", "slots_plane", "slots_world", "status", "iterations",
                          "solve_s", "notes"})


def _check_saved_world(saved, world: np.ndarray) -> None:
    """A saved ``slots_world`` (``None``: absent) is ``world`` to 1e-6 m."""
    if saved is None:
        return
    from planner.model import checks

    got = checks.finite_array("slots_world", saved, (3,))
    if got.shape != world.shape or not np.allclose(got, world, rtol=0.0, atol=1e-6):
        raise ValueError("slots_world is not where slots_plane lies in this scenario (the "
                         "world slots are derived, not settable)")


@dataclass(frozen=True)
class LayoutMetrics:
    """What a layout achieves on the plane (docs/model.md §6, §8)."""

    union_area_m2: float  # [m^2] area of the union of the slot disks
    coverage_pct: float  # [%] of the Voronoi reference
    enclosing_radius_m: float  # [m] R_s + max |s_i|
    mean_distance_m: float  # [m] mean slot distance to T1
    capture_prob: float  # [-] exact Gaussian capture probability for the given sigma
    min_pair_distance_m: float | None  # [m] None for a single slot
    min_altitude_m: float  # [m] lowest slot altitude

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def altitude_halfplane(scenario: Scenario) -> tuple[np.ndarray, float]:
    """The minimum-altitude constraint as ``g . s >= h`` on plane coordinates ``s``.

    ``z(s) = T1_z + s . (u_x[2], u_y[2]) >= min_altitude``.
    """
    g = scenario.basis[:, 2].copy()
    return g, float(scenario.min_altitude - scenario.t1[2])


def admissible(scenario: Scenario, pts: np.ndarray) -> np.ndarray:
    g, h = altitude_halfplane(scenario)
    return pts @ g >= h - 1e-9


def queue_order(slots: np.ndarray) -> np.ndarray:
    """Indices sorting plane points by distance to ``T1``, ties by angle in ``[0, 2 pi)``."""
    d = np.round(np.linalg.norm(slots, axis=1), 9)
    ang = np.mod(np.arctan2(slots[:, 1], slots[:, 0]), 2 * np.pi)
    return np.lexsort((np.round(ang, 9), d))



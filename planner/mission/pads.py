"""Launch sites: the ground pads a mission takes off from and lands on (docs/model.md §12).

``--launch grid[:SPACING]`` lays ``n`` pads on a square grid of ``SPACING`` metres (default
:data:`DEFAULT_SPACING_M` = 3 m, or where a tracking margin needs more, the least spacing
rounded up to 0.1 m: :func:`default_spacing`) on the ground ``z = 0``, centred below the
scenario's start box (where the paper's mid-air starts are drawn); ``--launch FILE.csv``
reads them from a file with a header row naming its columns:

- ``x,y`` (optionally ``z``): local coordinates [m] (x east, y north, z up);
- ``lat,lon`` (optionally ``alt``): WGS-84 degrees (``alt`` [m] in the datum of ``--origin``),
  converted to the local frame with :func:`planner.export.geo.geodetic_to_enu`, so they need
  ``--origin``.

Refused, with one line naming the first offending pad: a NaN or non-numeric value, a pad off
the ground (``|z| >`` :data:`GROUND_TOLERANCE_M`), two pads closer than the spacing (for a
file: :data:`DEFAULT_SPACING_M`, or :func:`least_spacing` if larger), fewer pads than UAVs.
A grid spacing below :func:`least_spacing` is refused too. A file with more pads than UAVs
gives its first ``n`` rows. Accepted pads are put on the ground exactly (``z = 0``).

Why the spacing matters: UAVs take off and land vertically, so two UAVs over pads ``s``
apart stay ``>= s`` apart however their climbs are timed (the 3-D distance is at least the
horizontal one, which a vertical motion leaves unchanged); ``s >= d_safe`` is what makes
every climb and descent safe (docs/model.md §12). The safety filter keeps braking corridors
``d_safe`` plus :data:`planner.executor.limiter.FILTER_MARGIN_M` apart, so two UAVs climbing
side by side exactly ``d_safe`` apart would be held on the ground: the least spacing is above
that (:func:`least_spacing`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass

import numpy as np

from planner.model import checks

__all__ = ["LaunchSpec", "parse_launch", "grid_pads", "read_pads_csv", "check_pads",
           "launch_pads", "launch_label", "pad_layers", "least_spacing", "default_spacing",
           "DEFAULT_SPACING_M",
           "GROUND_TOLERANCE_M"]

#: [m] default pad spacing of ``--launch grid`` and the least spacing of a pad file
DEFAULT_SPACING_M = 3.0
#: [m] a pad this far above or below the ground z = 0 is off the ground
GROUND_TOLERANCE_M = 0.05


def least_spacing(scenario) -> float:
    """[m] The least pad spacing: ``d_safe + 2E`` (the tracking margin's separation,
    :mod:`planner.model.margin`) plus twice the safety filter's margin (module
    docstring)."""
    from planner.executor.limiter import FILTER_MARGIN_M

    return scenario.separation + 2 * FILTER_MARGIN_M


def default_spacing(scenario) -> float:
    """[m] The spacing of ``--launch grid`` without one: :data:`DEFAULT_SPACING_M`, or
    where that is below :func:`least_spacing` (a tracking margin ``E >= 0.5 m`` with the
    default ``d_safe``), the least spacing rounded up to 0.1 m."""
    least = least_spacing(scenario)
    if DEFAULT_SPACING_M >= least:
        return DEFAULT_SPACING_M
    return math.ceil(least * 10 - 1e-9) / 10


@dataclass(frozen=True)
class LaunchSpec:
    """A parsed ``--launch`` value: ``kind`` ``"grid"`` (with ``spacing``; ``None``: the
    scenario's :func:`default_spacing`) or ``"file"`` (with ``path``)."""

    kind: str
    spacing: float | None = None
    path: str | None = None


def launch_label(spec: LaunchSpec, spacing: float) -> str:
    """The label of a launch site laid with ``spacing`` (the one :func:`launch_pads`
    returned): ``grid:SPACING`` or the file's path."""
    return f"grid:{spacing:g}" if spec.kind == "grid" else str(spec.path)


def parse_launch(text: str) -> LaunchSpec:
    """``grid``, ``grid:SPACING`` or ``FILE.csv`` -> :class:`LaunchSpec` (``ValueError``
    naming ``--launch`` otherwise)."""
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"--launch must be grid[:SPACING] or FILE.csv, got {text!r}")
    text = text.strip()
    if text == "grid" or text.startswith("grid:"):
        if text == "grid":
            return LaunchSpec("grid")
        raw = text[5:]
        try:
            spacing = float(raw)
        except ValueError:
            raise ValueError(f"--launch grid:SPACING needs a number of metres, got "
                             f"{raw!r}") from None
        if not math.isfinite(spacing) or spacing <= 0:
            raise ValueError(f"--launch grid:SPACING must be a finite spacing > 0 m, got "
                             f"{raw!r}")
        return LaunchSpec("grid", spacing=spacing)
    if not text.lower().endswith(".csv"):
        raise ValueError(f"--launch must be grid[:SPACING] or a .csv file of pads, got "
                         f"{text!r}")
    return LaunchSpec("file", path=text)


def check_grid_extent(n: int, spacing: float) -> None:
    """Refuse a grid of ``n`` pads at ``spacing`` [m] spanning over
    :data:`~planner.model.admissible.PAD_EXTENT_MAX_M` (before any pad is laid)."""
    from planner.model.admissible import PAD_EXTENT_MAX_M

    if spacing * (math.ceil(math.sqrt(n)) - 1) > PAD_EXTENT_MAX_M:
        raise ValueError(f"--launch grid:{spacing:g}: {n} pads at that spacing span over "
                         f"{PAD_EXTENT_MAX_M:g} m (a launch site, not a region: the missions "
                         "from pads that far apart would not fit in memory)")


def grid_pads(scenario, n: int, spacing: float = DEFAULT_SPACING_M) -> np.ndarray:
    """``(n, 3)`` pads on the ground: the first ``n`` points, row by row, of a grid of
    ``ceil(sqrt(n))`` columns at ``spacing`` [m], centred below the start box's centre."""
    n = checks.count("n", n)
    spacing = checks.positive("--launch grid spacing", spacing)
    check_grid_extent(n, spacing)
    if spacing < least_spacing(scenario):
        raise ValueError(f"--launch grid:{spacing:g}: pads must be more than d_safe + 2E = "
                         f"{scenario.separation:g} m apart to climb side by side (the "
                         "safety filter keeps them d_safe plus a margin apart)")
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    k = np.arange(n)
    centre = 0.5 * (np.asarray(scenario.start_low) + np.asarray(scenario.start_high))
    x = centre[0] + spacing * (k % cols - 0.5 * (cols - 1))
    y = centre[1] + spacing * (k // cols - 0.5 * (rows - 1))
    return np.stack([x, y, np.zeros(n)], axis=1)


def _rows(path: str) -> tuple[list[str], list[list[str]]]:
    from planner.model.files import readable_file

    readable_file(path, "--launch")  # a FIFO or a device would be read for ever
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    except OSError as exc:
        raise ValueError(f"--launch: cannot read {path!r}: {exc.strerror}") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"--launch: {path!r} is not a readable CSV file ({exc})") from None
    if not rows:
        raise ValueError(f"--launch: {path!r} is empty (a header x,y or lat,lon, then one "
                         "pad a row)")
    return [c.strip().lower() for c in rows[0]], rows[1:]


def _column_set(header: list[str], path: str) -> tuple[str, tuple[int, ...]]:
    for kind, names in (("local", ("x", "y", "z")), ("geodetic", ("lat", "lon", "alt"))):
        if names[0] in header and names[1] in header:
            idx = tuple(header.index(c) for c in names if c in header)
            return kind, idx
    raise ValueError(f"--launch: {path!r} needs a header row naming x,y[,z] or "
                     f"lat,lon[,alt] columns, got {','.join(header)!r}")


def read_pads_csv(path: str, origin=None) -> np.ndarray:
    """The pads of a CSV file ``(m, 3)`` [m] in the local frame, in file order (module
    docstring); ``origin`` (:class:`planner.export.geo.Origin`) for ``lat,lon`` files."""
    header, rows = _rows(path)
    kind, idx = _column_set(header, path)
    if kind == "geodetic" and origin is None:
        raise ValueError(f"--launch: {path!r} gives pads as lat,lon: place them with "
                         "--origin LAT,LON,ALT")
    values = np.zeros((len(rows), 3))
    if kind == "geodetic":
        values[:, 2] = origin.alt
    for r, row in enumerate(rows):
        for c, col in enumerate(idx):
            text = row[col].strip() if col < len(row) else ""
            try:
                v = float(text)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise ValueError(f"--launch: {path!r} row {r + 2}: {header[col]} must be a "
                                 f"finite number, got {text!r}")
            values[r, c] = v
    if kind == "geodetic":
        from planner.export.geo import geodetic_to_enu

        if np.any(np.abs(values[:, 0]) > 90) or np.any(np.abs(values[:, 1]) > 180):
            raise ValueError(f"--launch: {path!r}: a latitude is outside [-90, 90] or a "
                             "longitude outside [-180, 180] deg")
        values = geodetic_to_enu(origin, values)
    return values


def check_pads(pads, n: int, spacing: float, *, source: str = "--launch",
               t1=None) -> np.ndarray:
    """``pads`` ``(m, 3)`` checked for ``n`` UAVs at least ``spacing`` apart (module
    docstring), spanning at most :data:`~planner.model.admissible.PAD_EXTENT_MAX_M` on either
    ground axis and (given ``t1``) each at most that far from ``t1`` horizontally; returns
    the first ``n`` on the ground (``z = 0`` exactly)."""
    from scipy.spatial import cKDTree

    from planner.model.admissible import PAD_EXTENT_MAX_M

    n = checks.count("n", n)
    p = checks.finite_array(f"{source} pads", pads, (3,))
    if p.ndim != 2:
        raise ValueError(f"{source}: pads must be an (m, 3) array, got shape {p.shape}")
    if len(p) < n:
        raise ValueError(f"{source}: {len(p)} pads for n = {n} UAVs (one pad per UAV)")
    p = p[:n].copy()
    off = np.flatnonzero(np.abs(p[:, 2]) > GROUND_TOLERANCE_M)
    if len(off):
        k = int(off[0])
        raise ValueError(f"{source}: pad {k} is off the ground (z = {p[k, 2]:.6g} m; a pad "
                         f"lies within {GROUND_TOLERANCE_M:g} m of z = 0)")
    p[:, 2] = 0.0
    span = np.ptp(p[:, :2], axis=0)
    if np.max(span) > PAD_EXTENT_MAX_M:
        raise ValueError(f"{source}: the pads span {np.max(span):.6g} m, over "
                         f"{PAD_EXTENT_MAX_M:g} m (a launch site, not a region)")
    if t1 is not None:
        far = np.hypot(p[:, 0] - t1[0], p[:, 1] - t1[1])
        k = int(np.argmax(far))
        if far[k] > PAD_EXTENT_MAX_M:
            raise ValueError(f"{source}: pad {k} is {far[k]:.6g} m from T1 horizontally, "
                             f"over {PAD_EXTENT_MAX_M:g} m (a launch site, not a region)")
    limit = spacing * (1 - 1e-9)
    pairs = cKDTree(p[:, :2]).query_pairs(limit, output_type="ndarray") if n > 1 else []
    if len(pairs):
        d = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
        k = int(np.argmin(d))
        i, j = sorted(int(x) for x in pairs[k])
        raise ValueError(f"{source}: pads {i} and {j} are {d[k]:.6g} m apart, closer than "
                         f"the spacing {spacing:g} m")
    return p


def launch_pads(spec: LaunchSpec, scenario, n: int, origin=None) -> tuple[np.ndarray, float]:
    """``(pads (n, 3), spacing)`` of a :class:`LaunchSpec` for ``n`` UAVs, checked."""
    if scenario.ground_clearance > 0:
        raise ValueError(f"--launch: UAVs start and land on the ground, but the scenario's "
                         f"ground_clearance is {scenario.ground_clearance:g} m (must be 0)")
    if spec.kind == "grid":
        spacing = default_spacing(scenario) if spec.spacing is None else spec.spacing
        return check_pads(grid_pads(scenario, n, spacing), n, spacing,
                          t1=scenario.t1), spacing
    spacing = max(DEFAULT_SPACING_M, least_spacing(scenario))
    return check_pads(read_pads_csv(spec.path, origin), n, spacing,
                      source=f"--launch {spec.path}", t1=scenario.t1), spacing


def pad_layers(pads, radius: float) -> np.ndarray:
    """``(n,)`` int: a layer per pad such that two pads closer than ``radius`` (horizontally)
    are in different layers (greedy colouring in pad order; on a square grid of spacing
    ``s`` with ``s < radius <= s sqrt 2`` the chequerboard, two layers)."""
    from scipy.spatial import cKDTree

    p = np.asarray(pads, dtype=float)[:, :2]
    n = len(p)
    layer = np.zeros(n, dtype=np.int64)
    if n < 2:
        return layer
    pairs = cKDTree(p).query_pairs(radius * (1 - 1e-9), output_type="ndarray")
    neighbours = [[] for _ in range(n)]
    for i, j in pairs.tolist():  # planning time, once per mission: not a flight step
        neighbours[max(i, j)].append(min(i, j))
    for i in range(n):
        taken = {int(layer[j]) for j in neighbours[i]}
        layer[i] = next(c for c in range(len(taken) + 1) if c not in taken)
    return layer

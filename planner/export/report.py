"""Validation report of an exported plan: its flight through the executor, checked step by
step (docs/model.md §11).

The plan is flown by the executor (:func:`planner.plans.fly_plan`, ``record=True``, trial 0
of its seed: the starts the missions take off to). From the recorded positions alone, this
module recomputes, over time,

- the minimum separation of any pair, in continuous time: along each step the UAVs move on
  straight segments, and a pair ``r(s) = r0 + s dr`` is closest at
  ``s* = clip(-r0.dr / |dr|^2, 0, 1)`` (docs/model.md §6);
- the largest speed ``|x_{k+1} - x_k| / dt`` and step acceleration
  ``|v_{k+1} - v_k| / dt`` (from rest at ``t = 0``), and the lowest altitude;

and, per UAV, when it reached its slot against the threat's arrival ``t_arrive``. These are
an independent computation of what the executor tallies (``RunResult.min_pair_distance``,
``max_speed_mps``, ``max_accel_mps2``, ``min_altitude_m``); the report states both and the
tests check that they agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["FlightValidation", "validate_flight", "report_markdown", "plot_validation",
           "plot_mission", "validation_figure"]


@dataclass(frozen=True)
class FlightValidation:
    """Step-by-step checks of one trial of a recorded run.

    Attributes
    ----------
    t : (steps + 1,) float, s
    separation : (steps + 1,) float, m — least pair distance at ``t = 0``, then the least
        along each step ``k - 1 -> k`` (continuous time)
    speed, accel : (steps + 1,) float — largest speed [m/s] and step acceleration [m/s^2]
        of any UAV on the step ending at ``t`` (0 at ``t = 0``)
    altitude : (steps + 1,) float, m — lowest ``z`` at ``t``
    arrival_s : (n,) float, s — when each UAV started hovering on its slot (NaN: never)
    t_arrive : float, s — when the threat reaches the intercept plane
    executor : dict — the executor's own tallies of the trial, for comparison
    limits : dict — v_max, a_max, d_safe, d_collide, ground_clearance, 2 R_s
    """

    t: np.ndarray
    separation: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    altitude: np.ndarray
    arrival_s: np.ndarray
    t_arrive: float
    executor: dict
    limits: dict

    @property
    def min_separation(self) -> float:
        return float(self.separation.min())

    @property
    def max_speed(self) -> float:
        return float(self.speed.max())

    @property
    def max_accel(self) -> float:
        return float(self.accel.max())

    @property
    def min_altitude(self) -> float:
        return float(self.altitude.min())

    def to_dict(self) -> dict:
        last = float(np.nanmax(self.arrival_s)) if np.any(np.isfinite(self.arrival_s)) \
            else None
        return {"min_separation_m": self.min_separation, "max_speed_mps": self.max_speed,
                "max_accel_mps2": self.max_accel, "min_altitude_m": self.min_altitude,
                "arrival_s": self.arrival_s, "last_arrival_s": last,
                "t_arrive_s": self.t_arrive, "executor": self.executor, "limits": self.limits}


def _segment_min(p0: np.ndarray, p1: np.ndarray) -> float:
    """Least pair distance along the straight segments ``p0 -> p1`` ``(n, 3)``."""
    n = len(p0)
    i, j = np.triu_indices(n, 1)
    r0 = p0[i] - p0[j]
    dr = (p1[i] - p1[j]) - r0
    dd = np.einsum("pk,pk->p", dr, dr)
    s = np.clip(-np.einsum("pk,pk->p", r0, dr) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    s = np.where(dd > 0, s, 0.0)
    return float(np.linalg.norm(r0 + s[:, None] * dr, axis=1).min())


def validate_flight(result, trial: int = 0) -> FlightValidation:
    """:class:`FlightValidation` of ``trial`` of ``result`` (a run with ``record=True``)."""
    if result.trajectory is None:
        raise ValueError("result has no trajectory: fly the plan with record=True")
    if not 0 <= int(trial) < result.batch:
        raise ValueError(f"trial must be in [0, {result.batch - 1}], got {trial}")
    sc = result.scenario
    tr = result.trajectory[:, trial]  # (steps + 1, n, 3)
    steps = len(tr) - 1
    t = np.arange(steps + 1) * sc.dt
    i, j = np.triu_indices(result.n, 1)
    sep = np.full(steps + 1, np.inf)  # one UAV: no pair, no separation to keep
    if result.n > 1:
        sep[0] = np.linalg.norm(tr[0][i] - tr[0][j], axis=1).min()
        for k in range(1, steps + 1):  # per recorded step, not inside the executor
            sep[k] = _segment_min(tr[k - 1], tr[k])
    vel = np.concatenate([np.zeros((1, *tr.shape[1:])), np.diff(tr, axis=0) / sc.dt])
    speed = np.linalg.norm(vel, axis=-1).max(axis=1)
    accel = np.concatenate([[0.0], np.linalg.norm(np.diff(vel, axis=0), axis=-1)
                            .max(axis=1) / sc.dt])
    hover = result.hover_step[trial]
    arrival = np.where(hover >= 0, hover * sc.dt, np.nan)
    executor = {"min_pair_distance_m": float(result.min_pair_distance[trial]),
                "max_speed_mps": float(result.max_speed_mps[trial]),
                "max_accel_mps2": float(result.max_accel_mps2[trial]),
                "min_altitude_m": float(result.min_altitude_m[trial]),
                "collisions": int(result.collisions[trial]),
                "violations": int(result.violations[trial]),
                "ground_contacts": int(result.ground_contacts[trial])}
    # with a tracking margin E the flight is certified to d_safe + 2E and ground_clearance + E
    limits = {"v_max_mps": sc.v_max, "a_max_mps2": sc.a_max, "d_safe_m": sc.separation,
              "d_collide_m": sc.collide_distance, "ground_clearance_m": sc.clearance,
              "slot_spacing_m": 2 * sc.safety_radius}
    if sc.effective_margin > 0:
        limits["tracking_margin_m"] = sc.effective_margin
    return FlightValidation(t, sep, speed, accel, tr[..., 2].min(axis=1), arrival,
                            sc.t_arrive, executor, limits)


def _f(v, spec=".3f") -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else \
        format(v, spec)


def _plus(limits: dict, text: str) -> str:
    """``text`` when the flight was certified with a tracking margin, else nothing."""
    return text if limits.get("tracking_margin_m") else ""


def _ok(good) -> str:
    return "yes" if good else "**NO**"


def report_markdown(val: FlightValidation, missions, *, title: str, origin,
                    figure: str | None = None, slot_xyz=None, extra=None) -> str:
    """The Markdown report: the checks against the limits, one row per UAV (its slot from
    ``slot_xyz`` ``(n, 3)``, else where its timed reference ends), then the ``extra``
    lines."""
    lim, ex = val.limits, val.executor
    last = np.nanmax(val.arrival_s) if np.any(np.isfinite(val.arrival_s)) else math.nan
    lines = [f"# {title}", "",
             f"Origin {origin.lat:.7f}, {origin.lon:.7f}, {origin.alt:g} m (local x east, "
             "y north, z up; WGS-84). Flown by the executor (trial 0 of the plan's seed, "
             "recorded); every value below is recomputed from the recorded positions and "
             "compared with the executor's own tally.", ""]
    if figure:
        lines += [f"![validation]({figure})", ""]
    lines += ["| check | flight | executor | limit | within |", "|---|---|---|---|---|",
              f"| minimum separation (continuous time) [m] | {val.min_separation:.6f} | "
              f"{ex['min_pair_distance_m']:.6f} | >= d_safe{_plus(lim, ' + 2E')} "
              f"{lim['d_safe_m']:g} | "
              f"{_ok(val.min_separation >= lim['d_safe_m'])} |",
              f"| maximum speed [m/s] | {val.max_speed:.4f} | {ex['max_speed_mps']:.4f} | "
              f"<= v_max {lim['v_max_mps']:g} | "
              f"{_ok(val.max_speed <= lim['v_max_mps'] * (1 + 1e-9))} |",
              f"| maximum acceleration [m/s^2] | {val.max_accel:.4f} | "
              f"{ex['max_accel_mps2']:.4f} | <= a_max {lim['a_max_mps2']:g} | "
              f"{_ok(val.max_accel <= lim['a_max_mps2'] * (1 + 1e-9))} |",
              f"| minimum altitude [m] | {val.min_altitude:.4f} | {ex['min_altitude_m']:.4f} | "
              f">= {lim['ground_clearance_m']:g}{_plus(lim, ' (ground clearance + E)')} | "
              f"{_ok(val.min_altitude >= lim['ground_clearance_m'])} |",
              f"| last UAV on its slot [s] | {_f(float(last), '.2f')} | | "
              f"<= t_arrive {val.t_arrive:.2f} | "
              f"{_ok(bool(np.all(val.arrival_s <= val.t_arrive)))} |",
              f"| collisions / violations / ground contacts | | {ex['collisions']} / "
              f"{ex['violations']} / {ex['ground_contacts']} | 0 | "
              f"{_ok(ex['collisions'] == ex['violations'] == ex['ground_contacts'] == 0)} |",
              "", "## Per UAV", "",
              "| UAV | slot | start x, y, z [m] | slot x, y, z [m] | slot lat, lon [deg] | "
              "slot alt [m] | on slot [s] | margin to threat [s] | mission items |",
              "|---|---|---|---|---|---|---|---|---|"]
    from planner.export.geo import enu_to_geodetic

    for m in missions:
        a = val.arrival_s[m.uav]
        s = m.xyz[0]
        g = m.xyz[-1] if slot_xyz is None else np.asarray(slot_xyz[m.uav], dtype=float)
        lla = m.lla[-1] if slot_xyz is None else enu_to_geodetic(origin, g)
        lines.append(f"| {m.uav} | {m.slot} | {s[0]:.2f}, {s[1]:.2f}, {s[2]:.2f} | "
                     f"{g[0]:.2f}, {g[1]:.2f}, {g[2]:.2f} | {lla[0]:.7f}, {lla[1]:.7f} | "
                     f"{lla[2]:.2f} | {_f(float(a), '.2f')} | "
                     f"{_f(float(val.t_arrive - a), '.2f')} | {len(m.items)} |")
    lines += ["", "Separation is the least distance of any pair along each step (straight "
              "segments between recorded positions), speed and acceleration are "
              "|x_{k+1} - x_k| / dt and |v_{k+1} - v_k| / dt from rest; the reference CSVs "
              "hold the timed reference each mission's waypoints sample."]
    lines += list(extra or ())
    return "\n".join(lines) + "\n"


def plot_validation(val: FlightValidation, path, *, title: str) -> None:
    """A PNG of the checks over time and the arrivals against the threat's
    (:func:`validation_figure`)."""
    _save_png(lambda: validation_figure(val, title=title), path)


def plot_mission(audit, path, *, title: str, profile) -> None:
    """A PNG of the whole mission over time (:func:`planner.export.audit.mission_figure`)."""
    from planner.export.audit import mission_figure

    _save_png(lambda: mission_figure(audit, title=title, profile=profile), path)


def _save_png(make, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planner.io import atomic_write

    fig = make()

    def write(tmp):
        fig.savefig(tmp, dpi=110, format="png")

    try:
        atomic_write(path, write, suffix=".png")
    finally:
        plt.close(fig)


def validation_figure(val: FlightValidation, *, title: str):
    """The matplotlib figure of :func:`plot_validation`: (a)-(d) the checks over time
    against their limits, (e) per UAV the time it reached its slot (one bar from ``t = 0``
    to when it began hovering there; a cross at ``t_arrive`` for one that never did)
    against the threat's arrival."""
    import matplotlib.pyplot as plt

    lim = val.limits
    fig = plt.figure(figsize=(12, 7), layout="constrained")
    gs = fig.add_gridspec(2, 6)
    axes = [fig.add_subplot(gs[0, 0:2]), fig.add_subplot(gs[0, 2:4]),
            fig.add_subplot(gs[0, 4:6]), fig.add_subplot(gs[1, 0:3]),
            fig.add_subplot(gs[1, 3:6])]
    panels = [("(a) minimum pair separation [m]", val.separation,
               [(lim["d_safe_m"], "d_safe"), (lim["d_collide_m"], "d_collide"),
                (lim["slot_spacing_m"], "slot spacing 2 R_s")]),
              ("(b) maximum speed [m/s]", val.speed, [(lim["v_max_mps"], "v_max")]),
              ("(c) maximum step acceleration [m/s²]", val.accel,
               [(lim["a_max_mps2"], "a_max")]),
              ("(d) minimum altitude [m]", val.altitude,
               [(lim["ground_clearance_m"],
                 f"ground clearance ({lim['ground_clearance_m']:g} m)")])]
    for ax, (label, series, lines) in zip(axes, panels):
        ax.plot(val.t, series, color="tab:blue", lw=1.2, label="flight (any UAV)")
        for k, (value, name) in enumerate(lines):
            ax.axhline(value, color=("tab:red", "darkred", "grey")[k], ls=("--", "--", ":")[k],
                       lw=1, label=name)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("t [s]")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    _arrival_panel(axes[4], val)
    fig.suptitle(title, fontsize=11)
    return fig


def _arrival_panel(ax, val: FlightValidation) -> None:
    """Panel (e): per UAV a bar of its flight time to its slot, against ``t_arrive``."""
    uav = np.arange(len(val.arrival_s))
    on = np.isfinite(val.arrival_s)
    ax.bar(uav[on], val.arrival_s[on], color="tab:green",
           label="time the UAV reached its slot (began hovering)")
    if not on.all():
        ax.plot(uav[~on], np.full((~on).sum(), val.t_arrive), "x", color="darkred", ms=8,
                label="never reached its slot")
    ax.axhline(val.t_arrive, color="tab:red", ls="--", lw=1,
               label=f"threat arrives ({val.t_arrive:.2f} s)")
    ax.set_title("(e) when each UAV reached its slot, against the threat's arrival",
                 fontsize=10)
    ax.set_xlabel("UAV")
    ax.set_ylabel("t [s]")
    if len(uav) <= 30:  # one label per UAV while they fit
        ax.set_xticks(uav)
    ax.set_ylim(0, 1.2 * val.t_arrive)
    ax.legend(fontsize=8, loc="center left")

"""The whole exported mission checked from its timeline and its items (docs/model.md §11).

From the positions every UAV is to fly (the :class:`~planner.export.timeline.Timeline` the
timed CSVs hold) and the mission items written, :func:`audit_mission` computes

- per phase, the least distance of any pair in continuous time (along each step the UAVs
  move on straight segments; a pair ``r(s) = r0 + s dr`` is closest at
  ``s* = clip(-r0.dr / |dr|^2, 0, 1)``) against ``d_safe``;
- per axis, the largest horizontal speed, climb and descent rate (``x_{k+1} - x_k`` over
  ``dt``) and horizontal, upward and downward step accelerations (``v_{k+1} - v_k`` over
  ``dt``, from rest before the first step and to rest after the last), against the vehicle
  profile (3-D norms against ``v_xy``, ``a_xy`` for an isotropic one);
- the highest altitude against a ceiling, the least distance between two homes (pads);
- when the barrier was complete against the threat's arrival;
- from the items: the lowest takeoff altitude against the least the firmware accepts, the
  fastest commanded speed against the cap, that every mission ends landing on its home and
  fits in the firmware's mission storage;
- the waypoint paths flown in step (:func:`waypoint_path_xyz`): every UAV on the straight
  legs between its waypoints, at each step at the point of its leg nearest its timed
  reference, straight between steps; every pair of those motions in continuous time against
  ``d_safe``. That is the waypoint path's own certificate; the path deviation (how far the
  reference strays from its legs) within half the separation margin is only a sufficient
  bound for it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["MissionAudit", "audit_mission", "separation_over_time", "audit_rows",
           "mission_figure", "path_deviation", "waypoint_path_xyz", "waypoint_path_separation"]

_REL = 1e-9  # relative slack on limits (floating point)
#: [m] a takeoff raised by less is the same climb (the geodetic altitude of a point above the
#: pad differs from its local z by nanometres: the local vertical is not the ENU up)
_RAISE_M = 1e-3


@dataclass(frozen=True)
class MissionAudit:
    """Checks of one exported mission (module docstring); ``to_dict`` for the manifest."""

    t: np.ndarray
    separation: np.ndarray  # (K + 1,) least pair distance along the step ending at t
    altitude_max: np.ndarray  # (K + 1,) highest z at t
    speed_xy: np.ndarray  # (K + 1,) largest horizontal speed on the step ending at t
    speed_z: np.ndarray  # (K + 1, 2) largest climb, largest descent rate
    phases: list  # dicts: name, t_start_s, t_end_s, min_separation_m
    numbers: dict  # the scalar results and their limits

    def to_dict(self) -> dict:
        return {"phases": self.phases, **self.numbers}

    @property
    def ok(self) -> bool:
        return all(v for k, v in self.numbers.items() if k.endswith("_ok"))


def separation_over_time(xyz: np.ndarray) -> np.ndarray:
    """``(K + 1,)`` least pair distance: at ``t = 0``, then along each step (continuous
    time); ``inf`` for fewer than two UAVs."""
    steps, n = len(xyz) - 1, xyz.shape[1]
    sep = np.full(steps + 1, np.inf)
    if n < 2:
        return sep
    i, j = np.triu_indices(n, 1)
    sep[0] = np.linalg.norm(xyz[0, i] - xyz[0, j], axis=1).min()
    for k in range(1, steps + 1):  # per recorded step, over every pair
        r0 = xyz[k - 1, i] - xyz[k - 1, j]
        dr = (xyz[k, i] - xyz[k, j]) - r0
        dd = np.einsum("pk,pk->p", dr, dr)
        s = np.clip(-np.einsum("pk,pk->p", r0, dr) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
        sep[k] = np.linalg.norm(r0 + np.where(dd > 0, s, 0.0)[:, None] * dr, axis=1).min()
    return sep


def _kinematics(xyz: np.ndarray, dt: float, isotropic: bool) -> dict:
    """Step velocities (from and to rest) and their per-axis extremes."""
    v = np.diff(xyz, axis=0) / dt  # (K, n, 3)
    rest = np.zeros((1, *v.shape[1:]))
    a = np.diff(np.concatenate([rest, v, rest]), axis=0) / dt  # (K + 1, n, 3)
    if isotropic:
        sp, ac = np.linalg.norm(v, axis=-1), np.linalg.norm(a, axis=-1)
        return {"v_xy": sp, "v_up": sp, "v_down": sp, "a_xy": ac, "a_up": ac, "a_down": ac}
    return {"v_xy": np.linalg.norm(v[..., :2], axis=-1), "v_up": np.maximum(v[..., 2], 0.0),
            "v_down": np.maximum(-v[..., 2], 0.0),
            "a_xy": np.linalg.norm(a[..., :2], axis=-1), "a_up": np.maximum(a[..., 2], 0.0),
            "a_down": np.maximum(-a[..., 2], 0.0)}


def _phase_max(values: np.ndarray, axis: str, k0: int, k1: int) -> float:
    """Largest of a speed over a phase's steps ``k0 -> k1`` (rows ``k0 .. k1 - 1``) or of
    an acceleration inside it (at ``t_k0+1 .. t_k1-1``; the changes at the phase's ends
    involve the neighbouring phase's steps and count in the whole mission's rows)."""
    part = values[k0:k1] if axis.startswith("v") else values[k0 + 1:k1]
    return float(part.max()) if part.size else 0.0


def _pad_spacing(homes: np.ndarray) -> float:
    if len(homes) < 2:
        return math.inf
    i, j = np.triu_indices(len(homes), 1)
    return float(np.linalg.norm(homes[i, :2] - homes[j, :2], axis=1).min())


def path_deviation(mission) -> float:
    """[m] the farthest any point of ``mission``'s timed reference lies from the straight
    segment between the waypoints around it (``mission.path_steps``)."""
    p, worst = mission.xyz, 0.0
    steps = mission.path_steps
    for a, b in zip(steps[:-1], steps[1:]):
        seg, pts = p[b] - p[a], p[a:b + 1] - p[a]
        ll = float(seg @ seg)
        s = np.clip(pts @ seg / ll, 0.0, 1.0) if ll > 0 else np.zeros(len(pts))
        worst = max(worst, float(np.linalg.norm(pts - s[:, None] * seg, axis=1).max()))
    return worst


def waypoint_path_xyz(mission) -> np.ndarray:
    """``(K + 1, 3)`` [m]: ``mission``'s UAV flown along its waypoint path in step with its
    timed reference: at step ``k`` the point of the leg it is on (the straight segment between
    the corners ``mission.path_steps`` around ``k``) nearest its reference position; at a
    corner the corner itself, so the motion is continuous and stays on the legs."""
    p = np.asarray(mission.xyz, dtype=float)
    out = p.copy()
    steps = mission.path_steps
    for a, b in zip(steps[:-1], steps[1:]):
        seg, pts = p[b] - p[a], p[a:b + 1] - p[a]
        ll = float(seg @ seg)
        s = np.clip(pts @ seg / ll, 0.0, 1.0) if ll > 0 else np.zeros(len(pts))
        out[a:b + 1] = p[a] + s[:, None] * seg
    return out


def waypoint_path_separation(missions) -> np.ndarray:
    """``(K + 1,)`` least pair distance of every UAV flown along its waypoint path in step
    (:func:`waypoint_path_xyz`; continuous time, :func:`separation_over_time`)."""
    return separation_over_time(np.stack([waypoint_path_xyz(m) for m in missions], axis=1))


def _item_numbers(missions) -> dict:
    """Takeoff, speed and landing facts of the written items."""
    from planner.export.mavlink import MAV_CMD_NAV_LAND, mission_item_limit

    speeds = [s for m in missions for s in m.commanded_speeds]
    caps = [m.speed_cap for m in missions]
    lands = all(m.items[-1].command == MAV_CMD_NAV_LAND
                and m.items[-1].params[4:6] == m.home[:2] for m in missions)
    low = min(m.takeoff_altitude for m in missions)
    rows = max(len(m.items) + 1 for m in missions)  # row 0 (home) and the items
    limit = mission_item_limit(missions[0].firmware)
    return {"mission_items_max": rows, "mission_items_limit": limit,
            "mission_items_ok": rows <= limit, "takeoff_min_m": low,
            "takeoffs_raised": sum(m.takeoff_raised > _RAISE_M for m in missions),
            "takeoff_raised_max_m": max(m.takeoff_raised for m in missions),
            "commanded_speed_max_mps": max(speeds) if speeds else 0.0,
            "speed_cap_mps": min(caps), "speeds_clipped": sum(m.speeds_clipped for m in missions),
            "commanded_speed_ok": (max(speeds) if speeds else 0.0) <= min(caps) * (1 + _REL),
            "lands_on_home_ok": bool(lands),
            "path_deviation_max_m": max(path_deviation(m) for m in missions),
            "firmware": missions[0].firmware,
            "altitude_frame": missions[0].altitude_frame}


def audit_mission(timeline, missions, *, ceiling: float | None = None,
                  separation=None, path_separation=None) -> MissionAudit:
    """:class:`MissionAudit` of ``timeline`` and the ``missions`` made from it
    (``separation``: :func:`separation_over_time` of it, ``path_separation``:
    :func:`waypoint_path_separation` of the missions, if already computed)."""
    from planner.export.mavlink import min_takeoff_altitude

    prof, dt, xyz = timeline.profile, timeline.dt, timeline.xyz
    sep = separation_over_time(xyz) if separation is None else np.asarray(separation)
    kin = _kinematics(xyz, dt, prof.isotropic)
    t = timeline.t
    axes = ("v_xy", "a_xy") if prof.isotropic else ("v_xy", "v_up", "v_down", "a_xy",
                                                     "a_up", "a_down")
    phases = [{"name": name, "t_start_s": k0 * dt, "t_end_s": k1 * dt,
               "min_separation_m": float(sep[min(k0 + 1, k1):k1 + 1].min()),
               **{f"{ax}_max": _phase_max(kin[ax], ax, k0, k1) for ax in axes}}
              for name, k0, k1 in timeline.phases]  # the steps k0 -> k1 (k0 alone if empty)
    nums = {"n": timeline.n, "d_safe_m": timeline.d_safe, "min_separation_m": float(sep.min()),
            "separation_ok": bool(sep.min() >= timeline.d_safe)}
    for axis in ("v_xy", "a_xy") if prof.isotropic else ("v_xy", "v_up", "v_down", "a_xy",
                                                          "a_up", "a_down"):
        peak = float(kin[axis].max()) if kin[axis].size else 0.0
        limit = float(getattr(prof, axis))
        nums.update({f"{axis}_max": peak, f"{axis}_limit": limit,
                     f"{axis}_ok": peak <= limit * (1 + _REL)})
    top = float(xyz[..., 2].max())
    nums.update({"altitude_max_m": top, "ceiling_m": ceiling,
                 "ceiling_ok": ceiling is None or top <= ceiling,
                 "altitude_min_m": float(xyz[..., 2].min()),
                 "pad_spacing_min_m": _pad_spacing(timeline.homes),
                 "pad_spacing_ok": _pad_spacing(timeline.homes) >= timeline.d_safe,
                 "ground": timeline.ground, "t_arrive_s": timeline.t_arrive,
                 "barrier_s": timeline.barrier_s,
                 "barrier_late_s": max(0.0, timeline.barrier_s - timeline.t_arrive)
                 if math.isfinite(timeline.barrier_s) else None,
                 "barrier_ok": math.isfinite(timeline.barrier_s)
                 and timeline.barrier_s <= timeline.t_arrive,
                 "mission_s": float(t[-1]), "source": timeline.source})
    nums.update(_item_numbers(missions))
    margin = (nums["min_separation_m"] - timeline.d_safe) / 2
    path = waypoint_path_separation(missions) if path_separation is None \
        else np.asarray(path_separation)
    nums.update({"path_margin_m": margin,
                 "path_bound_holds": nums["path_deviation_max_m"] <= margin,
                 "path_separation_min_m": float(path.min()),
                 "path_ok": bool(path.min() >= timeline.d_safe)})
    need = min_takeoff_altitude(prof, missions[0].firmware)
    nums.update({"takeoff_need_m": need,
                 "takeoff_ok": nums["takeoff_min_m"] >= need * (1 - _REL)})
    xy = kin["v_xy"].max(axis=1) if kin["v_xy"].size else np.zeros(0)
    vz = np.stack([kin["v_up"].max(axis=1), kin["v_down"].max(axis=1)], axis=1) \
        if kin["v_up"].size else np.zeros((0, 2))
    return MissionAudit(t, sep, xyz[..., 2].max(axis=1), np.concatenate([[0.0], xy]),
                        np.concatenate([np.zeros((1, 2)), vz]), phases, nums)


def _ok(good) -> str:
    return "yes" if good else "**NO**"


def audit_rows(audit: MissionAudit) -> list:
    """Markdown lines: the mission checks, then separation per phase."""
    a = audit.numbers
    f = (lambda v, s=".3f": "—" if v is None or (isinstance(v, float) and not math.isfinite(v))
         else format(v, s))
    lines = ["## Whole mission (the timed CSVs and the mission items)", "",
             f"Positions: {a['source']}; {a['mission_s']:.1f} s; firmware {a['firmware']}, "
             f"altitudes {a['altitude_frame']}.", "",
             "| check | mission | limit | within |", "|---|---|---|---|",
             f"| minimum separation, continuous time [m] | {a['min_separation_m']:.4f} | "
             f">= d_safe {a['d_safe_m']:g} | {_ok(a['separation_ok'])} |"]
    names = {"v_xy": "horizontal speed [m/s]", "v_up": "climb rate [m/s]",
             "v_down": "descent rate [m/s]", "a_xy": "horizontal acceleration [m/s^2]",
             "a_up": "upward acceleration [m/s^2]", "a_down": "downward acceleration [m/s^2]"}
    if "v_up_max" not in a:  # isotropic: the 3-D norms
        names = {"v_xy": "speed |v| [m/s]", "a_xy": "acceleration |dv|/dt [m/s^2]"}
    for axis, label in names.items():
        lines.append(f"| {label} | {a[axis + '_max']:.4f} | <= {a[axis + '_limit']:g} | "
                     f"{_ok(a[axis + '_ok'])} |")
    lines += [f"| highest altitude [m] | {a['altitude_max_m']:.2f} | "
              f"<= ceiling {f(a['ceiling_m'], 'g')} | {_ok(a['ceiling_ok'])} |",
              f"| closest homes (pads) [m] | {f(a['pad_spacing_min_m'])} | >= d_safe "
              f"{a['d_safe_m']:g} | {_ok(a['pad_spacing_ok'])} |",
              f"| barrier complete [s] | {f(a['barrier_s'], '.2f')} | <= threat arrival "
              f"{a['t_arrive_s']:.2f} (late {f(a['barrier_late_s'], '.2f')}) | "
              f"{_ok(a['barrier_ok'])} |",
              f"| lowest takeoff above home [m] | {a['takeoff_min_m']:.3f} | >= "
              f"{a['takeoff_need_m']:g} ({a['takeoffs_raised']} raised, by up to "
              f"{a['takeoff_raised_max_m']:.3f} m) | {_ok(a['takeoff_ok'])} |",
              f"| takeoffs that follow the certified climb | "
              f"{a['n'] - a['takeoffs_raised']} of {a['n']} | all "
              f"(a raised takeoff climbs above the timeline) | "
              f"{_ok(a['takeoffs_raised'] == 0)} |",
              f"| fastest commanded speed [m/s] | {a['commanded_speed_max_mps']:.3f} | <= "
              f"{a['speed_cap_mps']:g} ({a['speeds_clipped']} legs clipped) | "
              f"{_ok(a['commanded_speed_ok'] and a['speeds_clipped'] == 0)} |",
              f"| every mission ends landing on its home | | | {_ok(a['lands_on_home_ok'])} |",
              f"| waypoint paths flown in step: minimum separation, continuous time [m] | "
              f"{a['path_separation_min_m']:.4f} | >= d_safe {a['d_safe_m']:g} | "
              f"{_ok(a['path_ok'])} |",
              f"| waypoint path: farthest reference point from it [m] | "
              f"{a['path_deviation_max_m']:.4f} | (min separation - d_safe) / 2 = "
              f"{a['path_margin_m']:.4f} would certify it alone | "
              + ("yes" if a["path_bound_holds"] else "no: the row above decides") + " |",
              f"| largest mission [rows of a .waypoints] | {a['mission_items_max']} | <= "
              f"{a['mission_items_limit']} ({a['firmware']} mission storage) | "
              f"{_ok(a['mission_items_ok'])} |",
              ""]
    speeds = [k for k in ("v_xy_max", "v_up_max", "v_down_max", "a_xy_max", "a_up_max",
                          "a_down_max") if k in audit.phases[0]]
    iso = "v_up_max" not in speeds
    heads = {"v_xy_max": "speed [m/s]" if iso else "horizontal speed [m/s]",
             "v_up_max": "climb [m/s]", "v_down_max": "descent [m/s]",
             "a_xy_max": "acceleration [m/s^2]" if iso else "horizontal acc. [m/s^2]",
             "a_up_max": "up acc. [m/s^2]", "a_down_max": "down acc. [m/s^2]"}
    lines += ["| phase | from [s] | to [s] | minimum separation [m] | "
              + " | ".join(heads[k] for k in speeds) + " |",
              "|---|---|---|---|" + "---|" * len(speeds)]
    lines += [f"| {p['name']} | {p['t_start_s']:.1f} | {p['t_end_s']:.1f} | "
              f"{f(p['min_separation_m'], '.4f')} | "
              + " | ".join(f"{p[k]:.3f}" for k in speeds) + " |" for p in audit.phases]
    lines += ["", "Waypoint paths flown in step: every UAV on the straight legs between its "
              "waypoints, at each step of the timed reference at the point of its leg nearest "
              "its reference, straight between steps; the least distance of every pair of "
              "those motions in continuous time is the row \"waypoint paths flown in step\", "
              "checked against d_safe directly. (Each UAV is within the farthest-point "
              "distance of its reference, so a pair loses at most twice it: within half the "
              "margin that bound alone would do.) An autopilot's own timing (vertical "
              "speeds, acceleration, corner rounding within its acceptance radius) is not "
              "covered: the CSVs carry the timing to track."]
    if not a["ground"]:
        lines += ["", "Mid-air starts: each home is the ground point below its start. The "
                  "climbs from the homes to the starts (the takeoff items) and the descents "
                  "back (the landing items) are not in the timed reference and no "
                  "certificate covers them; the closest homes above say how close those "
                  "climbs come. A launch site gives a mission certified from the ground."]
    return lines


def mission_figure(audit: MissionAudit, *, title: str, profile):
    """Matplotlib figure of the whole mission over time, phases shaded: (a) the least pair
    separation against ``d_safe``, (b) the highest altitude against the ceiling, (c) the
    largest horizontal speed, climb and descent rate against the profile."""
    import matplotlib.pyplot as plt

    a = audit.numbers
    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True, layout="constrained")
    sep = np.where(np.isfinite(audit.separation), audit.separation, np.nan)
    axes[0].plot(audit.t, sep, color="tab:blue", lw=1.1, label="least pair distance")
    axes[0].axhline(a["d_safe_m"], color="tab:red", ls="--", lw=1, label="d_safe")
    axes[0].set_ylabel("separation [m]")
    axes[1].plot(audit.t, audit.altitude_max, color="tab:green", lw=1.1,
                 label="highest UAV")
    if a["ceiling_m"] is not None:
        axes[1].axhline(a["ceiling_m"], color="tab:red", ls="--", lw=1, label="ceiling")
    axes[1].set_ylabel("altitude [m]")
    axes[2].plot(audit.t, audit.speed_xy, color="tab:blue", lw=1.0,
                 label="horizontal" if not profile.isotropic else "speed |v|")
    if not profile.isotropic:
        axes[2].plot(audit.t, audit.speed_z[:, 0], color="tab:orange", lw=1.0, label="climb")
        axes[2].plot(audit.t, audit.speed_z[:, 1], color="tab:purple", lw=1.0,
                     label="descent")
        for value, c in ((profile.v_up, "tab:orange"), (profile.v_down, "tab:purple")):
            axes[2].axhline(value, color=c, ls=":", lw=1)
    axes[2].axhline(profile.v_xy, color="tab:red", ls="--", lw=1, label="profile limit")
    axes[2].set_ylabel("speed [m/s]")
    axes[2].set_xlabel("mission time t [s]")
    shades = ("#f2f2f2", "#e0ecf8")
    for ax in axes:
        for k, p in enumerate(audit.phases):
            ax.axvspan(p["t_start_s"], p["t_end_s"], color=shades[k % 2], zorder=0)
        ax.axvline(a["t_arrive_s"], color="darkred", lw=0.8, ls="-.",
                   label="threat arrives" if ax is axes[0] else None)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    for p in audit.phases:
        axes[0].annotate(p["name"], ((p["t_start_s"] + p["t_end_s"]) / 2, 1.0),
                         xycoords=("data", "axes fraction"), ha="center", va="top",
                         fontsize=8)
    fig.suptitle(title, fontsize=11)
    return fig

"""The outcome of a flown mission, phase by phase (docs/model.md §12).

:class:`MissionResult` holds the whole flown trajectory (every ``dt`` from the pads to the
pads) and one :class:`PhaseReport` per phase: its steps and times, the executor's
continuous-time pair tally (minimum separation, violations, collisions), the filter's
brakes, the executor's kinematic audit and the per-axis audit of :func:`axis_audit` read off
the flown trajectory against the vehicle profile (:func:`limit_excess`), and the barrier's
completion against the threat's arrival.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["PhaseReport", "MissionResult", "axis_audit", "limit_excess", "AUDIT_KEYS"]

#: The per-axis audit's keys (:func:`axis_audit`), m/s and m/s^2.
AUDIT_KEYS = ("max_speed_mps", "max_accel_mps2", "max_horizontal_speed_mps", "max_climb_mps",
              "max_descent_mps", "max_horizontal_accel_mps2", "max_up_accel_mps2",
              "max_down_accel_mps2")
_REL_TOL = 1e-9  # a limit is exceeded beyond this relative slack (floating-point rounding)


def axis_audit(positions: np.ndarray, dt: float) -> dict:
    """Extremes of a trajectory ``(K + 1, n, 3)`` [m] that starts and ends at rest: the step
    velocities ``(x_{k+1} - x_k) / dt`` and their changes ``/ dt`` (at rest before the first
    step and after the last), in 3-D, horizontally (``x, y``) and vertically (climb and
    descent, up and down)."""
    v = np.diff(positions, axis=0) / dt
    zero = np.zeros((1,) + positions.shape[1:])
    a = np.diff(np.concatenate([zero, v, zero]), axis=0) / dt

    def top(x):
        return float(x.max()) if x.size else 0.0

    return {"max_speed_mps": top(np.linalg.norm(v, axis=-1)),
            "max_accel_mps2": top(np.linalg.norm(a, axis=-1)),
            "max_horizontal_speed_mps": top(np.linalg.norm(v[..., :2], axis=-1)),
            "max_climb_mps": max(0.0, top(v[..., 2])),
            "max_descent_mps": max(0.0, top(-v[..., 2])),
            "max_horizontal_accel_mps2": top(np.linalg.norm(a[..., :2], axis=-1)),
            "max_up_accel_mps2": max(0.0, top(a[..., 2])),
            "max_down_accel_mps2": max(0.0, top(-a[..., 2]))}


def limit_excess(audit: dict, profile) -> dict:
    """The limits of ``profile`` (:class:`planner.model.vehicle.VehicleProfile`) that
    ``audit`` (:func:`axis_audit`) exceeds: ``key -> (value, limit)``; empty when within.
    Isotropic: the 3-D speed and acceleration; per-axis: horizontal, climb, descent,
    horizontal, upward and downward acceleration."""
    if profile.isotropic:
        limits = {"max_speed_mps": profile.v_xy, "max_accel_mps2": profile.a_xy}
    else:
        limits = {"max_horizontal_speed_mps": profile.v_xy, "max_climb_mps": profile.v_up,
                  "max_descent_mps": profile.v_down,
                  "max_horizontal_accel_mps2": profile.a_xy,
                  "max_up_accel_mps2": profile.a_up, "max_down_accel_mps2": profile.a_down}
    return {k: (audit[k], lim) for k, lim in limits.items()
            if audit[k] > lim * (1 + _REL_TOL) + 1e-12}


@dataclass(frozen=True)
class PhaseReport:
    """One flown phase.

    Attributes
    ----------
    name : str — one of :data:`planner.mission.mission.PHASES`
    start_step, end_step : int — on the mission's step grid (times ``* dt``)
    dt : float, s
    settled : bool — every UAV at rest on its goal at the phase's end
    min_separation_m : float, m — least pair distance in continuous time during the phase
    violations, collisions : int — onsets of pairs closer than ``d_safe`` / ``d_collide``
    filter_brakes : int — UAV-steps on which the safety filter overrode the law
    ground_contacts : int — onsets of a UAV below ``ground_clearance``
    min_altitude_m : float, m
    audit : dict — :func:`axis_audit` of the phase's flown trajectory
    exceeded : dict — :func:`limit_excess` of it against the profile (empty: within)
    retries : int — times the phase was flown again from where UAVs stalled
        (:data:`planner.mission.fly.MAX_RETRIES`)
    filtered : bool — every run of the phase was flown behind the safety filter
    executor_audit : dict — the executor's own kinematic audit of the phase (largest speed
        and step acceleration, and the per-axis extremes where it kept them), which
        :attr:`audit` recomputes from the trajectory
    """

    name: str
    start_step: int
    end_step: int
    dt: float
    settled: bool
    min_separation_m: float
    violations: int
    collisions: int
    filter_brakes: int
    ground_contacts: int
    min_altitude_m: float
    audit: dict
    exceeded: dict
    retries: int = 0
    filtered: bool = True
    executor_audit: dict = field(default_factory=dict)

    @property
    def start_s(self) -> float:
        return self.start_step * self.dt

    @property
    def end_s(self) -> float:
        return self.end_step * self.dt

    def to_dict(self) -> dict:
        return {"phase": self.name, "start_s": self.start_s, "end_s": self.end_s,
                "settled": self.settled, "retries": self.retries, "filtered": self.filtered,
                "min_separation_m": self.min_separation_m,
                "violations": self.violations, "collisions": self.collisions,
                "filter_brakes": self.filter_brakes, "ground_contacts": self.ground_contacts,
                "min_altitude_m": self.min_altitude_m, "audit": dict(self.audit),
                "executor_audit": dict(self.executor_audit),
                "within_limits": not self.exceeded,
                "exceeded": {k: {"value": v, "limit": lim}
                             for k, (v, lim) in self.exceeded.items()}}


@dataclass(frozen=True)
class MissionResult:
    """A mission flown end to end (module docstring).

    Attributes
    ----------
    mission : planner.mission.mission.Mission
    phases : tuple of PhaseReport — in flight order, contiguous (``end_step`` of one is the
        ``start_step`` of the next)
    trajectory : (K + 1, n, 3) float, m — every UAV's flown position every ``dt``
    barrier_s : float, s — when the barrier was up: the first step at which every UAV had
        been at rest on its slot for a whole step (the executor's ``hover_step``, as the
        ``last_hover_s`` metric counts it); inf: never
    """

    mission: object
    phases: tuple
    trajectory: np.ndarray
    barrier_s: float

    @property
    def dt(self) -> float:
        return self.mission.scenario.dt

    @property
    def t(self) -> np.ndarray:
        """``(K + 1,)`` [s] the times of :attr:`trajectory`'s rows."""
        return np.arange(len(self.trajectory)) * self.dt

    @property
    def t_arrive_s(self) -> float:
        return float(self.mission.scenario.t_arrive)

    @property
    def late_s(self) -> float:
        """[s] how much later than the threat's arrival the barrier was up (0: in time)."""
        return max(0.0, self.barrier_s - self.t_arrive_s)

    @property
    def min_separation_m(self) -> float:
        return min(p.min_separation_m for p in self.phases)

    @property
    def violations(self) -> int:
        return sum(p.violations for p in self.phases)

    @property
    def within_limits(self) -> bool:
        return not any(p.exceeded for p in self.phases)

    def separation_per_step(self) -> np.ndarray:
        """``(K,)`` [m] the least pair distance during each step of :attr:`trajectory`, in
        continuous time (every UAV on a straight segment at constant speed within a step),
        ``inf`` for one UAV; pairs on a k-d tree of each step's midpoints, within the
        farthest two UAVs can move in a step (no ``(n, n)`` array)."""
        from scipy.spatial import cKDTree

        tr = self.trajectory
        out = np.full(len(tr) - 1, np.inf)
        if tr.shape[1] < 2:
            return out
        step = np.linalg.norm(np.diff(tr, axis=0), axis=-1).max()  # longest step [m]
        for k in range(len(tr) - 1):  # display and report only: not a flight step
            p0, p1 = tr[k], tr[k + 1]
            mid = 0.5 * (p0 + p1)
            d0 = cKDTree(mid).query(mid, k=2)[0][:, 1].min()
            pairs = cKDTree(mid).query_pairs(d0 + step, output_type="ndarray")
            i, j = pairs[:, 0], pairs[:, 1]
            r0, dr = p0[i] - p0[j], (p1[i] - p1[j]) - (p0[i] - p0[j])
            dd = np.einsum("pk,pk->p", dr, dr)
            s = np.where(dd > 0, np.clip(-np.einsum("pk,pk->p", r0, dr)
                                         / np.where(dd > 0, dd, 1.0), 0.0, 1.0), 0.0)
            out[k] = float(np.linalg.norm(r0 + s[:, None] * dr, axis=-1).min())
        return out

    def phase(self, name: str) -> PhaseReport:
        for p in self.phases:
            if p.name == name:
                return p
        raise ValueError(f"no phase {name!r}")

    def to_dict(self) -> dict:
        m = self.mission
        return {"n": m.n, "launch": m.launch, "pad_spacing_m": m.pad_spacing_m,
                "takeoff_altitude_m": m.takeoff_altitude_m, "hold_s": m.hold_s,
                "duration_s": (len(self.trajectory) - 1) * self.dt,
                "barrier_s": self.barrier_s, "t_arrive_s": self.t_arrive_s,
                "late_s": self.late_s, "in_time": self.barrier_s <= self.t_arrive_s,
                "makespan_from_ground_s": m.makespan_bound_s,
                "min_separation_m": self.min_separation_m, "violations": self.violations,
                "within_limits": self.within_limits, "vehicle": m.scenario.profile.name,
                "phases": [p.to_dict() for p in self.phases]}

    def run_result(self):
        """The whole flight as one :class:`planner.executor.result.RunResult` of batch 1
        (for :func:`planner.simulate.save_trajectory` and :mod:`planner.export.html`):
        ``start`` the pads, ``slot`` the slots, ``hover_step`` when each UAV was first at
        rest on its slot; the tallies over every phase."""
        from planner.executor.result import RunResult
        from planner.executor.state import Mode, Status

        m, tr = self.mission, self.trajectory
        steps = len(tr) - 1
        transit = self.phase("transit")
        hover = np.full((1, m.n), transit.end_step if np.isfinite(self.barrier_s) else -1)
        one = np.ones(1)

        def count(key):
            return np.array([sum(getattr(p, key) for p in self.phases)], dtype=np.int64)

        return RunResult(
            scenario=m.scenario, law="mission", mode=Mode.PLANNED, start=tr[:1].copy(),
            final_pos=tr[-1:].copy(), final_vel=np.zeros((1, m.n, 3)),
            status=np.full((1, m.n), Status.HOVERING, dtype=np.int8), slot=m.slots[None],
            assign_step=np.zeros((1, m.n), dtype=np.int64), hover_step=hover,
            trigger_step=np.full(1, -1, dtype=np.int64), violations=count("violations"),
            collisions=count("collisions"),
            min_pair_distance=one * self.min_separation_m, steps=steps, horizon_steps=steps,
            wall_s=0.0, cpu_s=0.0,
            max_speed_mps=one * max(p.audit["max_speed_mps"] for p in self.phases),
            max_accel_mps2=one * max(p.audit["max_accel_mps2"] for p in self.phases),
            min_altitude_m=one * min(p.min_altitude_m for p in self.phases),
            ground_contacts=count("ground_contacts"),
            safety=True, filter_brakes=count("filter_brakes"),
            start_conflicts=np.zeros(1, dtype=np.int64), trajectory=tr[:, None])

"""The admissible ranges of a scenario's numbers and of the quantities derived from them.

:class:`~planner.model.scenario.Scenario` checks every field against a stated range, and then
the quantities the rest of the project computes from the fields (step counts, the start
box's volume, squared distances), so that no input, however large or small, becomes an
``inf``, a NaN or an integer that does not fit further on. The ranges are wide (the paper's
scenario sits far inside each) and each has its reason:

- every coordinate (``p_start``, ``p_end``, the start box) within :data:`COORD_MAX_M` of the
  origin and every length at most that: 1000 km, beyond which a local frame over flat ground
  (docs/model.md §1) means nothing; squared distances then stay below ``1.2e13`` m^2;
- every length that must be positive at least :data:`LENGTH_MIN_M` (float64 still resolves
  ``1e-10`` m at 1000 km, so such lengths stay distinguishable from 0 everywhere);
- speeds in [:data:`SPEED_MIN`, :data:`SPEED_MAX`], accelerations in [:data:`ACCEL_MIN`,
  :data:`ACCEL_MAX`], ``dt`` at least :data:`DT_MIN` (its upper bound is the scenario's own);
- derived: the threat's flight to the plane, a UAV's braking from full speed and its flight
  from the start box's farthest corner to ``T1`` each at most :data:`STEPS_MAX` control
  steps (the paper's: 504, 15 and 179).

A saved scenario (a plan's or a result's, :meth:`Scenario.to_dict`) also holds the keys the
scenario derives (:data:`DERIVED`); they are read back only as a check that they are what
the fields give. A scenario file written by hand may not hold them: they are derived, not
settable.
"""

from __future__ import annotations

from planner.model import checks

__all__ = ["COORD_MAX_M", "LENGTH_MIN_M", "SPEED_MIN", "SPEED_MAX", "ACCEL_MIN", "ACCEL_MAX",
           "DT_MIN", "STEPS_MAX", "GAIN_MAX", "PAD_EXTENT_MAX_M", "DERIVED", "check_fields",
           "check_derived", "split_keys", "check_derived_keys"]

COORD_MAX_M = 1e6  #: [m] largest |coordinate| and largest length
LENGTH_MIN_M = 1e-6  #: [m] smallest positive length
SPEED_MIN, SPEED_MAX = 1e-6, 1e4  #: [m/s]
ACCEL_MIN, ACCEL_MAX = 1e-6, 1e7  #: [m/s^2]
DT_MIN = 1e-6  #: [s]
STEPS_MAX = 10**7  #: most control steps of any derived horizon
#: [law units] largest gain of a motion law (k_att, k_rep, eta, ...): a gain times the
#: largest length or speed above stays below 1e13, far from overflow, and the paper's gains
#: (0.1-3) sit six orders of magnitude inside
GAIN_MAX = 1e6
#: [m] the widest a set of launch pads may span on either ground axis, and the farthest a
#: pad may lie from T1 horizontally: a launch site, not a region (a 3-UAV mission from pads
#: 10 km apart already takes 0.6 GB of trajectories)
PAD_EXTENT_MAX_M = 1e4

#: Keys :meth:`Scenario.to_dict` adds to the fields (derived, not settable).
DERIVED = ("t1", "normal", "u_x", "u_y", "t_arrive", "arrive_steps")

#: Positive lengths [m] in [LENGTH_MIN_M, COORD_MAX_M]; then lengths that may be 0.
_LENGTHS = ("intercept_distance", "sensing_radius", "safety_radius", "plane_tolerance",
            "arrive_tolerance", "safe_distance", "collide_distance")
_LENGTHS0 = ("min_altitude", "ground_clearance", "start_separation", "tracking_margin")
_COORDS = ("p_start", "p_end", "start_low", "start_high")


def check_fields(sc) -> None:
    """Each field of ``sc`` (already finite, of the right sign) within its range (module
    docstring); ``ValueError`` naming the field."""
    for name in _COORDS:
        worst = max(abs(c) for c in getattr(sc, name))
        if worst > COORD_MAX_M:
            raise ValueError(f"{name} must have every coordinate within +-{COORD_MAX_M:g} m, "
                             f"got {getattr(sc, name)}: 1000 km is the most a local frame "
                             "over flat ground holds")
    for name in _LENGTHS:
        checks.in_range(name, getattr(sc, name), LENGTH_MIN_M, COORD_MAX_M, unit="m")
    for name in _LENGTHS0:
        value = getattr(sc, name)
        if value is not None:
            checks.in_range(name, value, 0.0, COORD_MAX_M, unit="m")
    for name in ("threat_speed", "v_max", "arrive_speed_tolerance"):
        checks.in_range(name, getattr(sc, name), SPEED_MIN, SPEED_MAX, unit="m/s")
    checks.in_range("a_max", sc.a_max, ACCEL_MIN, ACCEL_MAX, unit="m/s^2")
    if sc.dt < DT_MIN:
        raise ValueError(f"dt must be >= {DT_MIN:g} s, got {sc.dt!r}")


def check_derived(sc, length: float) -> None:
    """The vehicle's limits within range and the derived step counts at most
    :data:`STEPS_MAX` (module docstring); ``ValueError`` naming the fields behind them.
    ``length`` is the track's length ``|p_start - p_end|`` [m]."""
    import numpy as np

    v = sc.vehicle
    speeds = (sc.v_max,) if v is None else (v.v_xy, v.v_up, v.v_down)
    accels = (sc.a_max,) if v is None else (v.a_xy, v.a_up, v.a_down)
    if v is not None:
        for name in ("v_xy", "v_up", "v_down"):
            checks.in_range(f"vehicle.{name}", getattr(v, name), SPEED_MIN, SPEED_MAX,
                            unit="m/s")
        for name in ("a_xy", "a_up", "a_down") + (("jerk",) if v.jerk is not None else ()):
            checks.in_range(f"vehicle.{name}", getattr(v, name), ACCEL_MIN, ACCEL_MAX,
                            unit="m/s^3" if name == "jerk" else "m/s^2")
        for name in ("acceptance_radius", "min_takeoff_altitude", "tracking_margin"):
            checks.in_range(f"vehicle.{name}", getattr(v, name), 0.0, COORD_MAX_M,
                            unit="m")
    check_fields(sc)  # v_max, a_max again: a vehicle may have set them
    vname, aname = ("v_max", "a_max") if v is None else ("vehicle speeds", "accelerations")
    steps = (length - sc.intercept_distance) / sc.threat_speed / sc.dt
    _steps("threat_speed, dt", "the threat's flight to the plane (t_arrive / dt)", steps)
    _steps(f"{vname}, {aname}, dt", "braking from full speed (v / (a dt))",
           max(speeds) / min(accels) / sc.dt)
    n = (np.subtract(sc.p_end, sc.p_start)) / length
    t1 = np.asarray(sc.p_end) - sc.intercept_distance * n
    corners = np.array([[lo if k & (1 << i) else hi for i, (lo, hi) in
                         enumerate(zip(sc.start_low, sc.start_high))] for k in range(8)])
    far = float(np.max(np.linalg.norm(corners - t1, axis=1)))
    _steps(f"start_low, start_high, {vname}, dt",
           "the flight from the start box's farthest corner to T1 (d / (v dt))",
           far / min(speeds) / sc.dt)


def _steps(names: str, what: str, steps: float) -> None:
    if not steps <= STEPS_MAX:
        raise ValueError(f"{names}: {what} takes {steps:.3g} control steps, more than "
                         f"{STEPS_MAX:g} (the paper's scenario needs at most 504)")


def split_keys(d, fields, source: str, *, derived: bool) -> tuple[dict, dict]:
    """``(fields, derived)`` of the scenario mapping ``d``: an unknown key, or (without
    ``derived``, as in a scenario file written by hand) a derived one, is a ``ValueError``
    naming it, ``source`` and the settable keys."""
    if not isinstance(d, dict):
        raise ValueError(f"{source}: a scenario is a mapping of its fields, got "
                         f"{type(d).__name__}")
    settable = f"settable keys: {', '.join(fields)}"
    unknown = [k for k in d if k not in fields and k not in DERIVED]
    if unknown:
        raise ValueError(f"{source}: unknown scenario key {unknown[0]!r} ({settable})")
    given = {k: v for k, v in d.items() if k in DERIVED}
    if given and not derived:
        raise ValueError(f"{source}: {next(iter(given))!r} is derived, not settable "
                         f"(the scenario computes {', '.join(DERIVED)}; {settable})")
    return {k: v for k, v in d.items() if k in fields}, given


def check_derived_keys(sc, given: dict, source: str) -> None:
    """The derived keys ``given`` with a saved scenario are what ``sc``'s fields give (to
    1e-9 relative); ``ValueError`` naming the key and ``source`` otherwise."""
    import numpy as np

    for key, value in given.items():
        want = getattr(sc, key)
        if key == "arrive_steps":
            ok = type(value) is int and value == want
        else:
            try:
                got = np.asarray(value, dtype=float)
                ok = got.shape == np.shape(want) and bool(np.all(np.abs(got - want) <= 1e-9 * (
                    1.0 + np.abs(np.asarray(want)))))
            except (TypeError, ValueError, OverflowError):
                ok = False
        if not ok:
            shown = want.tolist() if isinstance(want, np.ndarray) else want
            raise ValueError(f"{source}: {key} = {value!r} is not what the scenario's fields "
                             f"give ({shown!r}): {key} is derived, not settable")

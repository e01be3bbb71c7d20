"""The compiled kernel's data layout: the records it takes and the indices of its parameter and
tally arrays. No numba here: :mod:`planner.executor.compiled` fills these before any kernel
is loaded.

A trial travels into the kernel as a :class:`Trial` of per-trial arrays (changed in place),
its fixed inputs as :class:`Inputs`, the parameters as :class:`Params` (a float64 and an
int64 array, indexed by the constants below) and the tally and audit as :class:`Tally`
(``counts`` int64, ``extremes`` float64, in/out).
"""

from __future__ import annotations

from collections import namedtuple

from planner.executor.state import Status

__all__ = ["Trial", "Inputs", "Params", "Tally", "N_FLOAT", "N_INT", "N_COUNTS", "N_EXTREMES"]

ASSEMBLING, QUEUED, ASSIGNED, HOVERING, HOLDING = (int(s) for s in Status)

# ---- Params.fp: float parameters (indices)
(DT, A_MAX, V_MAX, R_SENSE, D_FLOOR, K_ATT, K_REP, FADE_RADIUS, HOVER_RANGE, OMEGA, ETA,
 V_STALL, BETA_MAX, TARGET_TOL, A_BRAKE, BRAKE_STOP, D_SAFE, D_COLLIDE, Z_LOW, NEED,
 ARRIVE_TOL, ARRIVE_SPEED, ARRIVE_BRAKE, PLANE_TOL, SAFE2, LANDED, T1X, T1Y, T1Z, NX, NY,
 NZ, V_UP, V_DOWN, A_UP, A_DOWN, V_BOUND, A_BOUND, B_FLOOR, ARRIVE_FRACTION) = range(40)
N_FLOAT = 40
# A_MAX and V_MAX hold the profile's a_xy and v_xy (its 3-D bounds when ISOTROPIC); V_UP ..
# A_DOWN its vertical limits, V_BOUND, A_BOUND its speed_bound and accel_bound, B_FLOOR its
# least braking rate (planner.executor.axes.brake_floor).
# ---- Params.ip: integer parameters; REACH is 0 literal, 1 goal fade, 2 hover short range;
# ISOTROPIC is 1 for an isotropic vehicle profile, 0 for per-axis limits; AXIS_AUDIT is 1
# when the scenario has a vehicle (the audit then keeps the per-axis extremes), else 0
STALL_STEPS, REACH, BRAKING, FILTERED, STOP_SETTLED, ISOTROPIC, AXIS_AUDIT = range(7)
N_INT = 7
REACH_LITERAL, REACH_GOAL_FADE, REACH_HOVER_SHORT = 0, 1, 2
# ---- Tally.counts (int64) and Tally.extremes (float64)
TRIGGER, VIOLATIONS, COLLISIONS, CONTACTS, BRAKES = range(5)
N_COUNTS = 5
MIN_PAIR, MAX_SPEED, MAX_ACCEL, MIN_ALT = range(4)
# ... and the per-axis extremes (planner.executor.audit.AXES, in its order), kept only when
# ip[AXIS_AUDIT]: largest |v_xy|, v_z, -v_z, |dv_xy| / dt, dv_z / dt, -dv_z / dt (0 if never
# positive)
SPEED_XY, CLIMB, DESCENT, ACCEL_XY, ACCEL_UP, ACCEL_DOWN = range(4, 10)
AXIS_EXTREMES = (SPEED_XY, CLIMB, DESCENT, ACCEL_XY, ACCEL_UP, ACCEL_DOWN)
N_EXTREMES = 10

#: One trial's state (``SwarmState`` of one trial, the law's stall counters, the tally's pair
#: distances): pos, vel, target, slot (n, 3) float64; status (n,) int8; assign_step,
#: hover_step, stall (n,) int64; clear2 (M,) float64, the squared clearance of each candidate
#: slot; dist (n, n) float64, the pair distances at ``pos``.
Trial = namedtuple("Trial", "pos vel status target slot assign_step hover_step stall clear2 "
                            "dist")
#: tiebreak (n, 3) float64, the tie-break vectors; cands (M, 3) float64, the candidate slots;
#: uniforms (>= steps, n, >= 3) float64, the law's draws, row ``k`` for step ``k``.
Inputs = namedtuple("Inputs", "tiebreak cands uniforms")
#: fp (N_FLOAT,) float64, ip (N_INT,) int64.
Params = namedtuple("Params", "fp ip")
#: counts (N_COUNTS,) int64, extremes (N_EXTREMES,) float64.
Tally = namedtuple("Tally", "counts extremes")

"""Fly a :class:`~planner.verify.reference.Reference` with RotorPy (docs/verification.md).

Two engines fly the same vehicle model (RotorPy's multirotor: rotor speeds with first-order
motor lag, parasitic and rotor drag, its wind) under the same controller (RotorPy's SE3
geometric controller, its default gains), commanding rotor speeds:

- ``batched`` — RotorPy's ``BatchedMultirotor`` and ``BatchedSE3Control`` (PyTorch): every
  UAV of every trial is one row of one batch, integrated by fixed-step RK4 (RotorPy's
  ``rk4``) each ``sim_dt``;
- ``serial`` — RotorPy's ``Multirotor`` and ``SE3Control`` (numpy, scipy's RK45 each step),
  one vehicle at a time (no PyTorch needed; winds ``none`` and ``constant`` only).

The reference is fed as RotorPy's flat outputs: position (linear between the plan's samples),
velocity and acceleration (central differences, linear between samples), zero yaw. The
flown mission behind the safety filter changes its acceleration every plan step (the
executor's bang-bang tracking law and brakes: up to 7 m/s^2 from one 0.1 s step to the next
on a px4 mission); fed as it is, that square wave is more jerk than the airframe's attitude
loop can follow (one UAV of a 50-UAV px4 mission lost 2.5 m of height and 4.4 m of track),
so the acceleration feed-forward is averaged over ``window`` plan samples
(``--feedforward-window``, default :data:`FEEDFORWARD_WINDOW`; 1 feeds it as it is).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ENGINES", "SIM_DT", "FEEDFORWARD_WINDOW", "fly", "reference_at", "smoothed"]

ENGINES = ("batched", "serial")
SIM_DT = 0.01  # [s] RotorPy's usual step (its examples run at 100 Hz)
#: plan samples the acceleration feed-forward is averaged over (module docstring)
FEEDFORWARD_WINDOW = 3
#: RotorPy SE3Control's attitude gains when the parameter set has none (its defaults)
KP_ATT, KD_ATT = 310.0, 57.0


def smoothed(a: np.ndarray, window: int) -> np.ndarray:
    """``a`` ``(K + 1, n, 3)`` averaged over ``window`` (odd) consecutive samples, centred
    (fewer at the ends, which are at rest); ``window`` 1 returns ``a``."""
    if window <= 1:
        return a
    if window % 2 == 0:
        raise ValueError(f"--feedforward-window {window}: must be odd")
    half = window // 2
    c = np.concatenate([np.zeros((1, *a.shape[1:])), np.cumsum(a, axis=0)])
    k = np.arange(len(a))
    lo, hi = np.maximum(k - half, 0), np.minimum(k + half + 1, len(a))
    return (c[hi] - c[lo]) / (hi - lo)[:, None, None]


def reference_at(ref, times: np.ndarray, window: int = 1
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration ``(len(times), n, 3)`` of ``ref`` at ``times``;
    the acceleration feed-forward averaged over ``window`` plan samples (:func:`smoothed`;
    the positions, against which the error is measured, are the reference's)."""
    v, a = ref.derivatives()
    a = smoothed(a, window)
    idx = np.clip(np.searchsorted(ref.t, times, side="right") - 1, 0, len(ref.t) - 2)
    w = ((times - ref.t[idx]) / ref.dt)[:, None, None]

    def lerp(x):
        return x[idx] * (1 - w) + x[idx + 1] * w

    return lerp(ref.positions), lerp(v), lerp(a)


def wind_series(wind, num: int, steps: int, sim_dt: float, altitude: float,
                seed: int) -> np.ndarray:
    """``(steps + 1, num, 3)`` [m/s] RotorPy's wind for every vehicle at every step (its
    none / constant / Dryden models do not depend on the vehicle's position), drawn here once
    before the flight (the gusts do not depend on how the batch is flown)."""
    if wind.kind != "dryden":
        return np.broadcast_to(np.asarray(wind.mean, float), (steps + 1, num, 3))
    import torch

    gust = wind.build(num, sim_dt, altitude, seed)
    out = np.zeros((steps + 1, num, 3))
    with torch.no_grad():
        for s in range(1, steps + 1):
            out[s] = gust.update(s * sim_dt, None).numpy()
    return out


def _batched(frame, W: np.ndarray, x0: np.ndarray, P, V, A, sim_dt: float,
             reps: int) -> np.ndarray:
    """``(steps + 1, B, 3)`` flown by RotorPy's batched engine from ``x0`` ``(B, 3)`` in the
    wind ``W`` ``(steps + 1, B, 3)``; the reference rows ``(steps + 1, m, 3)`` are tiled
    ``reps`` times (``B = reps * m``)."""
    import torch
    from rotorpy.controllers.quadrotor_control import BatchedSE3Control
    from rotorpy.vehicles.multirotor import BatchedMultirotor, BatchedMultirotorParams

    dev = torch.device("cpu")
    num = len(x0)
    params = BatchedMultirotorParams([frame.params] * num, num, dev)

    def t64(x):
        return torch.as_tensor(np.ascontiguousarray(x), dtype=torch.double)

    state = {"x": t64(x0), "v": torch.zeros(num, 3, dtype=torch.double),
             "q": t64(np.tile([0.0, 0.0, 0.0, 1.0], (num, 1))),
             "w": torch.zeros(num, 3, dtype=torch.double),
             "wind": torch.zeros(num, 3, dtype=torch.double),
             "rotor_speeds": torch.full((num, 4), frame.hover_rotor_speed, dtype=torch.double)}
    vehicle = BatchedMultirotor(params, num, state, dev, control_abstraction="cmd_motor_speeds",
                                aero=True, integrator="rk4")
    kp = torch.full((num,), float(frame.params.get("kp_att", KP_ATT)), dtype=torch.double)
    kd = torch.full((num,), float(frame.params.get("kd_att", KD_ATT)), dtype=torch.double)
    ctrl = BatchedSE3Control(params, num, dev, kp_att=kp, kd_att=kd)
    zeros, zero1 = torch.zeros(num, 3, dtype=torch.double), torch.zeros(num, dtype=torch.double)

    def flat(s):
        return {"x": t64(P[s]).repeat(reps, 1), "x_dot": t64(V[s]).repeat(reps, 1),
                "x_ddot": t64(A[s]).repeat(reps, 1), "x_dddot": zeros, "x_ddddot": zeros,
                "yaw": zero1, "yaw_dot": zero1}

    out = np.empty((len(P), num, 3))
    out[0] = x0
    idxs = np.arange(num)
    with torch.no_grad():
        control = ctrl.update(0.0, state, flat(0))
        for s in range(1, len(P)):  # time steps; every vehicle at once inside
            state["wind"] = t64(W[s])
            state = vehicle.step(state, control, sim_dt, idxs=idxs)
            control = ctrl.update(s * sim_dt, state, flat(s))
            out[s] = state["x"].numpy()
    return out


def _serial(frame, wind, x0: np.ndarray, P, V, A, sim_dt: float) -> np.ndarray:
    """The same flight with RotorPy's numpy ``Multirotor`` / ``SE3Control``, one vehicle at
    a time (the reference of vehicle ``b`` is UAV ``b % n``'s)."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.multirotor import Multirotor

    if wind.kind == "dryden":
        raise ValueError("--engine serial: flies --wind none or constant only (the Dryden "
                         "gusts need the batched engine)")
    n = P.shape[1]
    out = np.empty((len(P), len(x0), 3))
    for b in range(len(x0)):  # vehicles (the reference engine; the batched one has none)
        state = {"x": np.array(x0[b], float), "v": np.zeros(3), "q": np.array([0, 0, 0, 1.0]),
                 "w": np.zeros(3), "wind": np.array(wind.mean, float),
                 "rotor_speeds": np.full(4, frame.hover_rotor_speed)}
        vehicle = Multirotor(frame.params, initial_state=state,
                             control_abstraction="cmd_motor_speeds", aero=True)
        ctrl = SE3Control(frame.params)

        def flat(s):
            return {"x": P[s, b % n], "x_dot": V[s, b % n], "x_ddot": A[s, b % n],
                    "x_dddot": np.zeros(3), "x_ddddot": np.zeros(3), "yaw": 0.0,
                    "yaw_dot": 0.0}

        control = ctrl.update(0.0, state, flat(0))
        out[0, b] = state["x"]
        for s in range(1, len(P)):
            state["wind"] = np.array(wind.mean, float)
            state = vehicle.step(state, control, sim_dt)
            control = ctrl.update(s * sim_dt, state, flat(s))
            out[s, b] = state["x"]
    return out


def fly(ref, frame, wind, offsets: np.ndarray, *, engine: str = "batched",
        sim_dt: float = SIM_DT, seed: int = 0,
        window: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``(t (S + 1,), positions (S + 1, trials, n, 3))``: every UAV of ``ref`` flown from its
    first reference point plus ``offsets`` ``(trials, n, 3)``, each trial one draw (all of
    them rows of one batch: its cost per step hardly grows with the rows)."""
    if engine not in ENGINES:
        raise ValueError(f"--engine {engine}: not one of {', '.join(ENGINES)}")
    steps = int(round(ref.t[-1] / sim_dt))
    times = np.arange(steps + 1) * sim_dt
    P, V, A = reference_at(ref, times, window)
    trials, n = offsets.shape[:2]
    x0 = (ref.positions[0][None] + offsets).reshape(trials * n, 3)
    if engine == "serial":
        flown = _serial(frame, wind, x0, P, V, A, sim_dt)
        return times, flown.reshape(len(times), trials, n, 3)
    W = wind_series(wind, trials * n, steps, sim_dt, float(max(P[..., 2].max(), 1.0)), seed)
    flown = _batched(frame, W, x0, P, V, A, sim_dt, trials)
    return times, flown.reshape(len(times), trials, n, 3)

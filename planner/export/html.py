"""Interactive 3D view of a recorded run: a self-contained plotly page (docs/model.md §11).

``planner.simulate --html FILE.html`` and ``planner.solve --simulate --html FILE.html`` write
it. The page holds plotly.js itself (``include_plotlyjs=True``: it opens offline, about
4.7 MB of it is plotly.js) and, for one trial,

- the UAVs as an animation over time (time slider, play and pause buttons), coloured by
  status, with hover text per UAV: id, status, slot, speed;
- their paths (faint), their starts, the coverage disks of radius ``R_s`` around the slots on
  the intercept plane;
- the whole threat track from ``P_start`` to its arrival point ``T1`` on the plane, and the
  threat itself moving along it.

The axes are the scenario's local frame (x east, y north, z up) at equal scale. The camera
opens on the barrier; zoom out to see the whole track. A run that stopped early because
every UAV hovered is held (the UAVs hover) until the threat arrives, so the last frame
shows the barrier the threat meets; the page opens on that frame, and play runs the flight
from the start. Frames are subsampled to at most ``max_frames``.

A ground mission (``phases``: its flown phases, :func:`planner.mission.commands.
write_mission_html`) labels and colours every UAV by the mission phase of the frame
(takeoff, transit, hold, return, landing) instead of its executor status, so the return
and the landing are not shown as hovering on the slots.
"""

from __future__ import annotations

import numpy as np

__all__ = ["run_figure", "write_html", "STATUS_COLOURS"]

#: Marker colour of each status name (and of each mission phase)
STATUS_COLOURS = {"assembling": "orange", "queued": "orange", "flying to slot": "goldenrod",
                  "hovering": "green", "holding": "red", "takeoff": "darkorange",
                  "transit": "goldenrod", "hold": "green", "return": "royalblue",
                  "landing": "purple"}


def _phase_at(phases, k: int) -> str:
    """The mission phase of step ``k``: the one whose steps ``start <= k < end`` hold it
    (the last phase from its start on)."""
    for name, start, end in phases:
        if start <= k < end:
            return name
    return phases[-1][0] if k >= phases[-1][1] else phases[0][0]


def _status_at(result, trial: int, k: int) -> list:
    from planner.executor.state import Mode, Status

    hover = result.hover_step[trial]
    assign = result.assign_step[trial]
    final = result.status[trial]
    names = []
    for i in range(result.n):  # display only: per UAV labels of one frame
        if final[i] == Status.HOLDING and k >= result.steps:
            names.append("holding")
        elif 0 <= hover[i] <= k:
            names.append("hovering")
        elif result.mode is Mode.PLANNED or 0 <= assign[i] <= k:
            names.append("flying to slot")
        else:
            names.append("assembling")
    return names


def _disks(centres: np.ndarray, u: np.ndarray, v: np.ndarray, radius: float, sides: int = 32):
    """Vertices and triangles of filled disks (one fan each) in the plane spanned by
    ``u``, ``v``."""
    ang = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    rim = radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)  # (sides, 3)
    verts, tri = [], []
    for c_idx, c in enumerate(centres):
        base = c_idx * (sides + 1)
        verts.append(c[None])
        verts.append(c + rim)
        for s in range(sides):
            tri.append((base, base + 1 + s, base + 1 + (s + 1) % sides))
    return np.concatenate(verts), np.asarray(tri)


def run_figure(result, *, trial: int = 0, title: str | None = None, max_frames: int = 120,
               phases=None):
    """The plotly figure of ``trial`` of ``result`` (a run with ``record=True``);
    ``phases``: ``(name, start_step, end_step)`` of a mission's phases (module docstring)."""
    import plotly.graph_objects as go

    from planner.model import checks

    if result.trajectory is None:
        raise ValueError("result has no trajectory: run the executor with record=True")
    if not 0 <= int(trial) < result.batch:
        raise ValueError(f"trial must be in [0, {result.batch - 1}], got {trial}")
    max_frames = checks.count("max_frames", max_frames)
    phases = _checked_phases(phases)
    sc = result.scenario
    tr = result.trajectory[:, trial]  # (steps + 1, n, 3)
    n, steps = result.n, len(tr) - 1
    vel = np.concatenate([np.zeros((1, n, 3)), np.diff(tr, axis=0) / sc.dt])
    speed = np.linalg.norm(vel, axis=-1)
    # hold a settled run (every UAV hovering, at rest) until the threat arrives
    last_step = max(steps, sc.arrive_steps) if result.steps < result.horizon_steps else steps
    ks = np.unique(np.linspace(0, last_step, min(max_frames, last_step + 1)).round()
                   .astype(int))
    slots = result.slot[trial]
    ok = np.all(np.isfinite(slots), axis=1)

    def moving(k):  # the animated traces at step k: the UAVs and the threat
        return [_uav_trace(result, trial, k, speed, phases), _threat_trace(sc, k)]

    traces, track = _static_traces(sc, tr, slots[ok])
    animated = [len(traces), len(traces) + 1]
    traces += moving(int(ks[-1]))  # opens on the end
    frames = [go.Frame(name=f"{k * sc.dt:.1f}", traces=animated, data=moving(int(k)))
              for k in ks]
    label = title or f"{result.law}, N = {n}, trial {trial}"
    fig = go.Figure(data=traces, frames=frames)
    fig.update_layout(
        title=dict(text=f"{label} — local frame x east, y north, z up [m]", x=0.02),
        scene=_scene(sc, tr, track, slots[ok]),
        legend=dict(x=0.99, xanchor="right", y=0.95, bgcolor="rgba(255,255,255,0.7)"),
        margin=dict(l=0, r=0, t=40, b=0), **_controls(frames))
    return fig


def _threat_at(sc, t: float) -> np.ndarray:
    """[m] the threat's position at ``t`` [s] (at ``T1`` from its arrival on)."""
    return np.asarray(sc.p_start, dtype=float) + min(t, sc.t_arrive) * sc.threat_speed * \
        sc.normal


def _checked_phases(phases):
    """``phases`` as a tuple of ``(name, start, end)`` with known names, or ``None``."""
    if phases is None:
        return None
    out = tuple((str(name), int(a), int(b)) for name, a, b in phases)
    unknown = [name for name, _, _ in out if name not in STATUS_COLOURS]
    if not out or unknown:
        raise ValueError(f"phases must be (name, start_step, end_step) of the mission "
                         f"phases, got {unknown or 'none'}")
    return out


def _uav_trace(result, trial: int, k: int, speed: np.ndarray, phases=None):
    """The UAVs of ``trial`` at step ``k`` (held at the last step after it), coloured by
    status (by mission phase with ``phases``), with their hover text."""
    import plotly.graph_objects as go

    sc = result.scenario
    tr = result.trajectory[:, trial]
    steps = len(tr) - 1
    slots = result.slot[trial]
    kk = min(k, steps)
    status = _status_at(result, trial, k) if phases is None else \
        [_phase_at(phases, k)] * result.n
    label = "status" if phases is None else "phase"
    text = []
    for i in range(result.n):
        slot = slots[i]
        where = (f"({slot[0]:.1f}, {slot[1]:.1f}, {slot[2]:.1f}) m"
                 if np.all(np.isfinite(slot)) and status[i] != "assembling" else "none yet")
        text.append(f"UAV {i}<br>{label}: {status[i]}<br>slot: {where}<br>"
                    f"speed: {speed[kk, i] if k <= steps else 0.0:.2f} m/s<br>"
                    f"t = {k * sc.dt:.1f} s")
    p = tr[kk]
    return go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="markers", name="UAVs",
                        marker=dict(size=4, color=[STATUS_COLOURS[s] for s in status]),
                        hovertext=text, hoverinfo="text")


def _threat_trace(sc, k: int):
    """The threat at step ``k``."""
    import plotly.graph_objects as go

    q = _threat_at(sc, k * sc.dt)
    return go.Scatter3d(x=[q[0]], y=[q[1]], z=[q[2]], mode="markers", name="threat",
                        marker=dict(size=5, color="red", symbol="x"),
                        hovertext=[f"threat, t = {k * sc.dt:.1f} s"], hoverinfo="text")


def _static_traces(sc, tr: np.ndarray, slots: np.ndarray):
    """The traces that do not move: paths, starts, coverage disks around the (assigned)
    ``slots``, the threat track and ``T1``; and the track's two ends ``(2, 3)``."""
    import plotly.graph_objects as go

    n, steps = tr.shape[1], len(tr) - 1
    t1, p_start = sc.t1, np.asarray(sc.p_start, dtype=float)
    sub = tr[:: max(1, steps // 200)]
    sub = np.concatenate([sub, tr[-1:]])
    paths = np.full(((len(sub) + 1) * n, 3), np.nan)
    for i in range(n):  # display only: one polyline per UAV, NaN-separated
        paths[i * (len(sub) + 1): i * (len(sub) + 1) + len(sub)] = sub[:, i]
    traces = [go.Scatter3d(x=paths[:, 0], y=paths[:, 1], z=paths[:, 2], mode="lines",
                           name="paths", line=dict(color="steelblue", width=2),
                           opacity=0.35, hoverinfo="skip"),
              go.Scatter3d(x=tr[0, :, 0], y=tr[0, :, 1], z=tr[0, :, 2], mode="markers",
                           name="starts", marker=dict(size=2, color="grey"),
                           hoverinfo="skip")]
    if len(slots):
        verts, tri = _disks(slots, sc.u_x, sc.u_y, sc.safety_radius)
        traces.append(go.Mesh3d(x=verts[:, 0], y=verts[:, 1], z=verts[:, 2], i=tri[:, 0],
                                j=tri[:, 1], k=tri[:, 2], color="mediumseagreen",
                                opacity=0.45, name=f"coverage disks (R_s = "
                                f"{sc.safety_radius:g} m)", showlegend=True,
                                hoverinfo="skip"))
    track = np.stack([p_start, t1])
    traces.append(go.Scatter3d(x=track[:, 0], y=track[:, 1], z=track[:, 2], mode="lines",
                               name="threat track", line=dict(color="red", width=3,
                                                              dash="dash"),
                               hovertext=[f"threat start P_start ({p_start[0]:g}, "
                                          f"{p_start[1]:g}, {p_start[2]:g}) m",
                                          "arrival T1"], hoverinfo="text"))
    traces.append(go.Scatter3d(x=[t1[0]], y=[t1[1]], z=[t1[2]], mode="markers",
                               name=f"threat arrival T1 (t = {sc.t_arrive:.2f} s)",
                               marker=dict(size=6, color="darkred", symbol="diamond"),
                               hovertext=[f"T1 ({t1[0]:.1f}, {t1[1]:.1f}, {t1[2]:.1f}) m, "
                                          f"threat arrives at {sc.t_arrive:.2f} s"],
                               hoverinfo="text"))
    return traces, track


def _scene(sc, tr: np.ndarray, track: np.ndarray, slots: np.ndarray) -> dict:
    """Axes at equal scale around everything drawn, the camera on the barrier with the
    starts in view (in the scene's normalised coordinates)."""
    t1 = sc.t1
    pts = np.concatenate([tr.reshape(-1, 3), track, slots])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = float((hi - lo).max())
    lo, hi = lo - 0.02 * span, hi + 0.02 * span
    ratio = (hi - lo) / (hi - lo).max()
    focus = np.concatenate([tr.reshape(-1, 3), [t1]])
    mid_focus = 0.4 * (0.5 * (focus.min(axis=0) + focus.max(axis=0))) + 0.6 * t1
    centre = ((mid_focus - lo) / (hi - lo) - 0.5) * ratio
    reach = float(((focus.max(axis=0) - focus.min(axis=0)) / (hi - lo) * ratio).max())
    eye = centre + 0.55 * reach * np.array([-0.9, -1.3, 0.8])
    return dict(xaxis=dict(title="x east [m]", range=[lo[0], hi[0]]),
                yaxis=dict(title="y north [m]", range=[lo[1], hi[1]]),
                zaxis=dict(title="z up [m]", range=[lo[2], hi[2]]),
                aspectmode="manual", aspectratio=dict(x=ratio[0], y=ratio[1], z=ratio[2]),
                camera=dict(center=dict(x=centre[0], y=centre[1], z=centre[2]),
                            eye=dict(x=eye[0], y=eye[1], z=eye[2])))


def _controls(frames) -> dict:
    """The play and pause buttons and the time slider over ``frames`` (opening on the
    last)."""
    slider_steps = [dict(method="animate", label=f.name,
                         args=[[f.name], dict(mode="immediate", frame=dict(duration=0,
                                                                           redraw=True),
                                              transition=dict(duration=0))])
                    for f in frames]
    play = dict(label="▶ play", method="animate",
                args=[None, dict(frame=dict(duration=80, redraw=True),
                                 transition=dict(duration=0))])
    pause = dict(label="❚❚ pause", method="animate",
                 args=[[None], dict(mode="immediate", frame=dict(duration=0, redraw=False))])
    return dict(updatemenus=[dict(type="buttons", direction="left", x=0.02, y=0.06,
                                  xanchor="left", buttons=[play, pause])],
                sliders=[dict(active=len(frames) - 1, x=0.2, len=0.78, y=0.06,
                              steps=slider_steps, currentvalue=dict(prefix="t = ",
                                                                    suffix=" s"))])


def write_html(result, path, *, trial: int = 0, title: str | None = None,
               max_frames: int = 120, phases=None):
    """Write the page of :func:`run_figure` to ``path`` (atomically, self-contained)."""
    from pathlib import Path

    from planner.io import atomic_write

    fig = run_figure(result, trial=trial, title=title, max_frames=max_frames, phases=phases)

    def write(tmp):
        fig.write_html(tmp, include_plotlyjs=True, full_html=True, auto_play=False,
                       default_height="100vh", default_width="100%")

    return atomic_write(Path(path), write, suffix=".html")

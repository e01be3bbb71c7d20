"""The export folder of ``planner.solve --export DIR --origin LAT,LON,ALT`` (docs/model.md
§11).

For ``n`` UAVs (a plan's, :func:`export_plan`, or a ground mission's, :func:`export_mission`),
``DIR`` receives, with ``ii`` the UAV index (zero-padded):

- ``uav_ii.plan`` — QGroundControl plan; ``uav_ii.waypoints`` — ``QGC WPL 110`` mission
  (:mod:`planner.export.formats`, items by :mod:`planner.export.mission`);
  ``uav_ii_reference.csv`` — the timed reference, the whole timeline of that UAV
  (:mod:`planner.export.timeline`);
- ``show.skyc`` (Skybrush) and ``crazyswarm2/uav_ii.csv`` (Crazyswarm2, with
  ``crazyswarm2/initial_positions.csv``) — every UAV's timed reference as a piecewise cubic
  through all its samples (:mod:`planner.export.show`);
- ``report.md``, ``report.png`` and ``mission.png`` — the validation of the flight through
  the executor (:mod:`planner.export.report`) and the checks of the whole mission from its
  timeline and items (:mod:`planner.export.audit`);
- ``export.json`` — the manifest: origin, layout, seed, firmware, altitude frame, phases,
  the checks and every file written. It is written last, so a folder with a manifest holds
  a complete export.

A folder is written only if it is new, empty, or holds an earlier export (its
``export.json``): the files of that earlier export are then replaced, and those the new one
does not write again (UAVs beyond the new ``n``) are removed; files the manifest does not
list are left alone. Any other non-empty folder is refused before any work, so an export
never mixes with unrelated files or with a stale, larger swarm.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["MANIFEST", "EXPORT_FORMAT", "check_export_dir", "export_plan", "export_mission",
           "fly_for_export"]

MANIFEST = "export.json"
#: [m] waypoints are added where the timeline strays farther than this from the straight
#: path between two of them: 0.9 of half the separation margin (a pair flown along the
#: waypoint paths in step loses at most twice it), between these bounds
PATH_TOLERANCE_M = 0.25
PATH_TOLERANCE_MIN_M = 0.01
#: [m] where the waypoint paths flown in step come closer than d_safe at the tolerance above,
#: it is halved down to this while the largest mission still fits in the firmware's storage
PATH_TOLERANCE_FLOOR_M = 0.001
EXPORT_FORMAT = "swarmbarrier-export/1"


def _previous_files(folder: Path) -> list | None:
    """Files listed by the manifest in ``folder`` (``None``: no readable manifest)."""
    from planner.io import read_json

    try:
        doc = read_json(folder / MANIFEST, what="export manifest")
    except ValueError:
        return None
    if not isinstance(doc, dict) or doc.get("format") != EXPORT_FORMAT:
        return None
    files = doc.get("files")
    return [f for f in files if isinstance(f, str) and "/" not in f and f not in ("", ".", "..")] \
        if isinstance(files, list) else None


def check_export_dir(path, option: str = "--export") -> Path:
    """``path`` as a folder an export may write (module docstring); ``ValueError`` naming
    ``option`` otherwise."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{option} {str(path)!r} exists and is not a folder")
    if folder.is_dir() and any(folder.iterdir()) and _previous_files(folder) is None:
        raise ValueError(f"{option} {str(path)!r} is a non-empty folder that holds no "
                         f"swarmbarrier export ({MANIFEST}); give a new or empty folder, or "
                         "one an earlier export wrote")
    return folder


def fly_for_export(plan, *, record: bool = True):
    """Trial 0 of ``plan``'s seed flown by the executor (:func:`planner.plans.fly_plan`):
    the flight the missions reproduce. Its starts are the plan's (checked)."""
    from planner.model.rng import trial_rngs
    from planner.plans import fly_plan

    result, _ = fly_plan(plan.scenario, plan.layout.slots_world,
                         trial_rngs(plan.seed, plan.n, 1), record=record)
    if not np.array_equal(result.start[0], plan.starts):
        raise RuntimeError("the executor's trial 0 does not start from the plan's starts")
    return result


def export_plan(plan, origin, directory, *, result=None, waypoint_interval_s: float = 1.0,
                label: str | None = None, firmware: str = "px4",
                altitude_frame: str = "relative", ceiling: float | None = None,
                hold_s: float = 0.0, show_scale: float = 1.0) -> dict:
    """Write the export folder of ``plan`` placed at ``origin`` (module docstring): its
    timeline (:func:`planner.export.timeline.plan_timeline`, mid-air starts).

    Parameters
    ----------
    plan : planner.plans.Plan
    origin : planner.export.geo.Origin
    directory : path of the folder (checked by :func:`check_export_dir`)
    result : RunResult, optional — trial 0 of the plan flown with ``record=True``
        (:func:`fly_for_export`); flown here if omitted
    waypoint_interval_s : float, s — timeline time between two waypoints
    label : str — the plan's name in the report (default: its layout method)
    firmware : "px4" or "ardupilot"; altitude_frame : "relative" or "amsl"
    ceiling : float, m, optional — the highest altitude the report accepts
    hold_s : float, s — hold on the slots this long after the threat's arrival
    show_scale : float — position scale of the Crazyswarm2 files (times by its square root;
        :mod:`planner.export.crazyswarm`)

    Returns
    -------
    dict — the manifest (also written as ``export.json``)
    """
    from planner.export.report import validate_flight
    from planner.export.timeline import plan_timeline

    folder = check_export_dir(directory, "directory")
    if result is None:
        result = fly_for_export(plan)
    elif result.trajectory is None or not np.array_equal(result.start[0], plan.starts):
        raise ValueError("result must be trial 0 of the plan flown with record=True "
                         "(fly_for_export)")
    timeline = plan_timeline(plan, result, hold_s=hold_s)
    val = validate_flight(result, 0)  # before any file: a failure leaves the folder as it was
    label = label or plan.layout.method.value
    return _write_export(folder, timeline, val, origin, label=label, seed=plan.seed,
                         slot_xyz=plan.layout.slots_world[plan.assignment],
                         settings=dict(firmware=firmware, altitude_frame=altitude_frame,
                                       waypoint_interval_s=waypoint_interval_s),
                         ceiling=ceiling, extra={"hold_s": hold_s}, show_scale=show_scale)


def export_mission(result, origin, directory, *, waypoint_interval_s: float = 1.0,
                   label: str | None = None, firmware: str = "px4",
                   altitude_frame: str = "relative", ceiling: float | None = None,
                   show_scale: float = 1.0) -> dict:
    """Write the export folder of a ground mission flown end to end (``result``, a
    :class:`planner.mission.MissionResult`): every UAV from its pad to its landing on it
    (:func:`planner.export.timeline.mission_timeline`). The other parameters are
    :func:`export_plan`'s.

    Returns
    -------
    dict — the manifest (also written as ``export.json``)
    """
    from planner.export.report import validate_flight
    from planner.export.timeline import mission_timeline

    folder = check_export_dir(directory, "directory")
    timeline = mission_timeline(result)
    val = validate_flight(result.run_result(), 0)
    m = result.mission
    label = label or m.plan.layout.method.value
    return _write_export(folder, timeline, val, origin, label=label, seed=m.plan.seed,
                         slot_xyz=m.slots,
                         settings=dict(firmware=firmware, altitude_frame=altitude_frame,
                                       waypoint_interval_s=waypoint_interval_s),
                         ceiling=ceiling, extra={"mission": result.to_dict()},
                         show_scale=show_scale)


def _path_missions(timeline, origin, settings: dict, sep) -> tuple:
    """``(missions, path_tolerance_m, path_separation)``: the missions of ``timeline`` at the
    path tolerance the separation margin gives (:data:`PATH_TOLERANCE_M`), and, while their
    waypoint paths flown in step (:func:`planner.export.audit.waypoint_path_separation`)
    come closer than ``d_safe`` although the timeline does not, at half the tolerance, down
    to :data:`PATH_TOLERANCE_FLOOR_M`, as long as the largest mission still fits in the
    firmware's mission storage (:func:`planner.export.mavlink.mission_item_limit`)."""
    from planner.export.audit import waypoint_path_separation
    from planner.export.mavlink import mission_item_limit
    from planner.export.mission import uav_missions

    d_safe = timeline.d_safe
    margin = (float(sep.min()) - d_safe) / 2
    tol = min(PATH_TOLERANCE_M, max(PATH_TOLERANCE_MIN_M, 0.9 * margin))
    missions = uav_missions(timeline, origin, path_tolerance_m=tol, **settings)
    path = waypoint_path_separation(missions)
    limit = mission_item_limit(settings["firmware"])
    while sep.min() >= d_safe > path.min() and tol / 2 >= PATH_TOLERANCE_FLOOR_M:
        finer = uav_missions(timeline, origin, path_tolerance_m=tol / 2, **settings)
        if max(len(m.items) + 1 for m in finer) > limit:
            break
        tol, missions, path = tol / 2, finer, waypoint_path_separation(finer)
    return missions, tol, path


def _write_export(folder: Path, timeline, val, origin, *, label: str, seed: int, slot_xyz,
                  settings: dict, ceiling, extra: dict, show_scale: float = 1.0) -> dict:
    """Missions from ``timeline``, checked (:func:`planner.export.audit.audit_mission`), then
    every file, the manifest last."""
    from planner.export.audit import audit_mission, audit_rows, separation_over_time
    from planner.export.formats import plan_document, reference_csv, waypoints_text
    from planner.export.report import plot_mission, plot_validation, report_markdown
    from planner.io import write_json, write_text

    from planner.model import checks

    if ceiling is not None:
        checks.positive("ceiling", ceiling)
    checks.positive("show_scale", show_scale)
    previous = _previous_files(folder) if folder.is_dir() else None
    sep = separation_over_time(timeline.xyz)
    missions, tol, path_sep = _path_missions(timeline, origin, settings, sep)
    audit = audit_mission(timeline, missions, ceiling=ceiling, separation=sep,
                          path_separation=path_sep)
    width = max(2, len(str(timeline.n - 1)))
    files = []
    folder.mkdir(parents=True, exist_ok=True)
    for m in missions:
        stem = f"uav_{m.uav:0{width}d}"
        cruise = max(m.commanded_speeds, default=m.speed_cap)
        write_json(folder / f"{stem}.plan",
                   plan_document(m, cruise_speed=cruise, hover_speed=cruise))
        write_text(folder / f"{stem}.waypoints", waypoints_text(m))
        write_text(folder / f"{stem}_reference.csv", reference_csv(m))
        files += [f"{stem}.plan", f"{stem}.waypoints", f"{stem}_reference.csv"]
    title = f"Validation: planned {label}, N = {timeline.n}, seed {seed}"
    plot_validation(val, folder / "report.png", title=title)
    plot_mission(audit, folder / "mission.png", title=f"Whole mission: {label}, "
                 f"N = {timeline.n}, seed {seed}", profile=timeline.profile)
    write_text(folder / "report.md",
               report_markdown(val, missions, title=title, origin=origin, figure="report.png",
                               slot_xyz=slot_xyz,
                               extra=["", "![mission](mission.png)", "", *audit_rows(audit)]))
    files += ["report.md", "report.png", "mission.png"]
    from planner.export.show import write_show_files

    show = write_show_files(folder, timeline, title=title, show_scale=show_scale,
                            manifest=folder / MANIFEST)
    files += show.pop("files")
    frame = settings["altitude_frame"]
    manifest = {"format": EXPORT_FORMAT, "origin": origin.to_dict(), "layout": label,
                "n": timeline.n, "seed": seed,
                "waypoint_interval_s": settings["waypoint_interval_s"],
                "path_tolerance_m": tol,
                "firmware": settings["firmware"], "altitude_frame": frame,
                "frame": ("MAV_FRAME_GLOBAL_RELATIVE_ALT (3): altitude above each UAV's home"
                          if frame == "relative" else "MAV_FRAME_GLOBAL (0): absolute "
                          "altitude in the datum of the origin's ALT")
                + "; commands without a position in MAV_FRAME_MISSION (2)",
                "dt_s": timeline.dt, "ground": timeline.ground,
                "d_safe_m": timeline.d_safe, "vehicle": timeline.profile.name,
                "phases": audit.phases, "mission_checks": audit.to_dict(),
                "validation": val.to_dict(), "show_formats": show, **extra, "files": files}
    for stale in sorted(set(previous or ()) - set(files) - {MANIFEST}):
        (folder / stale).unlink(missing_ok=True)
    write_json(folder / MANIFEST, manifest)
    return manifest

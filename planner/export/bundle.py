"""The export folder of ``planner.solve --export DIR --origin LAT,LON,ALT`` (docs/model.md
§11).

For a plan of ``n`` UAVs, ``DIR`` receives, with ``ii`` the UAV index (zero-padded):

- ``uav_ii.plan`` — QGroundControl plan; ``uav_ii.waypoints`` — ``QGC WPL 110`` mission;
  ``uav_ii_reference.csv`` — the timed reference (:mod:`planner.export.mission`);
- ``report.md`` and ``report.png`` — the validation of the plan's flight through the
  executor (:mod:`planner.export.report`);
- ``export.json`` — the manifest: origin, layout, seed, the validation numbers and every
  file written. It is written last, so a folder with a manifest holds a complete export.

A folder is written only if it is new, empty, or holds an earlier export (its
``export.json``): the files of that earlier export are then replaced, and those the new one
does not write again (UAVs beyond the new ``n``) are removed; files the manifest does not
list are left alone. Any other non-empty folder is refused before any work, so an export
never mixes with unrelated files or with a stale, larger swarm.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["MANIFEST", "EXPORT_FORMAT", "check_export_dir", "export_plan", "fly_for_export"]

MANIFEST = "export.json"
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
                label: str | None = None) -> dict:
    """Write the export folder of ``plan`` placed at ``origin`` (module docstring).

    Parameters
    ----------
    plan : planner.plans.Plan
    origin : planner.export.geo.Origin
    directory : path of the folder (checked by :func:`check_export_dir`)
    result : RunResult, optional — trial 0 of the plan flown with ``record=True``
        (:func:`fly_for_export`); flown here if omitted
    waypoint_interval_s : float, s — reference time between two waypoints
    label : str — the plan's name in the report (default: its layout method)

    Returns the manifest (also written as ``export.json``).
    """
    from planner.executor.reference import SPEED_FRACTION
    from planner.export.mission import (
        plan_document,
        reference_csv,
        uav_missions,
        waypoints_text,
    )
    from planner.export.report import plot_validation, report_markdown, validate_flight
    from planner.io import write_json, write_text

    folder = check_export_dir(directory, "directory")
    previous = _previous_files(folder) if folder.is_dir() else None
    missions = uav_missions(plan, origin, waypoint_interval_s=waypoint_interval_s)
    if result is None:
        result = fly_for_export(plan)
    elif result.trajectory is None or not np.array_equal(result.start[0], plan.starts):
        raise ValueError("result must be trial 0 of the plan flown with record=True "
                         "(fly_for_export)")
    val = validate_flight(result, 0)  # before any file: a failure leaves the folder as it was
    sc = plan.scenario
    label = label or plan.layout.method.value
    width = max(2, len(str(plan.n - 1)))
    cruise = SPEED_FRACTION * sc.v_max
    files = []
    folder.mkdir(parents=True, exist_ok=True)
    for m in missions:
        stem = f"uav_{m.uav:0{width}d}"
        write_json(folder / f"{stem}.plan",
                   plan_document(m, cruise_speed=cruise, hover_speed=cruise))
        write_text(folder / f"{stem}.waypoints", waypoints_text(m))
        write_text(folder / f"{stem}_reference.csv", reference_csv(m))
        files += [f"{stem}.plan", f"{stem}.waypoints", f"{stem}_reference.csv"]
    title = f"Validation: planned {label}, N = {plan.n}, seed {plan.seed}"
    plot_validation(val, folder / "report.png", title=title)
    write_text(folder / "report.md",
               report_markdown(val, missions, title=title, origin=origin, figure="report.png"))
    files += ["report.md", "report.png"]
    manifest = {"format": EXPORT_FORMAT, "origin": origin.to_dict(), "layout": label,
                "n": plan.n, "seed": plan.seed, "waypoint_interval_s": waypoint_interval_s,
                "frame": "MAV_FRAME_GLOBAL (0): absolute altitude in the datum of the "
                         "origin's ALT; DO_CHANGE_SPEED in MAV_FRAME_MISSION (2)",
                "validation": val.to_dict(), "files": files}
    for stale in sorted(set(previous or ()) - set(files) - {MANIFEST}):
        (folder / stale).unlink(missing_ok=True)
    write_json(folder / MANIFEST, manifest)
    return manifest

"""The command line of ``python -m planner.solve``: its parser and the checks of its arguments
that run before any work (the output paths, the export folder, the scenario-dependent limits
and the resource guards)."""

from __future__ import annotations

import re

from planner.cli import (Parser, UsageError, add_force_option, add_scenario_option,
                         add_vehicle_option, nonnegative_float, nonnegative_int, output_path,
                         positive_float, positive_int, ranged_float)
from planner.export.mavlink import ALTITUDE_FRAMES, FIRMWARES
from planner.model.admissible import COORD_MAX_M

__all__ = ["METHODS", "build_parser", "origin_arg", "launch_arg", "negative_origin",
           "checked_outputs", "checked_work"]

#: argparse type of --ceiling [m above the ground]: within the scenario's coordinate range
_CEILING = ranged_float(0.0, COORD_MAX_M, low_open=True)

#: The layout methods, in the order computed (:class:`planner.layouts.base.Method` values).
METHODS = ("grid", "hex", "compact", "capture")


def build_parser() -> Parser:
    """The parser of ``python -m planner.solve``."""
    p = Parser(
        prog="python -m planner.solve",
        description="Plan a UAV barrier on the intercept plane: layouts (grid = the paper's "
                    "polar-grid greedy, hex = hexagonal lattice, compact = minimum enclosing "
                    "radius NLP, capture = maximum Gaussian capture probability NLP), their "
                    "metrics and provable bounds; with --simulate, fly them and compare with "
                    "the paper's online hybrid. Same seed, same layouts, on any machine.")
    p.add_argument("--n", type=positive_int, default=20, help="number of UAVs / slots")
    p.add_argument("--method", action="append", choices=METHODS,
                   help="layout method to compute (repeatable; default: all four)")
    p.add_argument("--sigma", type=positive_float, default=5.0,
                   help="std. dev. [m] of the threat's crossing point on the plane")
    p.add_argument("--min-altitude", type=nonnegative_float, default=None,
                   help="lowest admissible slot altitude above ground [m] (default: the "
                        "scenario's, 1 m in the paper's scenario)")
    p.add_argument("--seed", type=nonnegative_int, default=0,
                   help="root seed of the layout search and of the simulated trials")
    add_scenario_option(p)
    add_vehicle_option(p)
    p.add_argument("--time-cap", type=positive_float, default=None, metavar="S",
                   help="opt-in wall-clock cap [s] per NLP search; with it, results may "
                        "depend on the machine's speed (default: none, the search stops "
                        "on its count budget)")
    p.add_argument("--simulate", action="store_true", help="also fly the layouts")
    p.add_argument("--trials", type=positive_int, default=10, help="trials for --simulate")
    p.add_argument("--json", metavar="PATH", help="write results as JSON ('-' = stdout)")
    p.add_argument("--plot", metavar="PATH.png", help="write a PNG of the layouts")
    p.add_argument("--save-plan", metavar="PATH.json",
                   help="write the plan of one layout (scenario, slots, assignment of trial "
                        "0's starts, bounds) for planner.simulate --plan")
    p.add_argument("--plan-method", choices=METHODS, default=None,
                   help="layout saved by --save-plan, exported by --export and shown by "
                        "--html (default: compact if computed, else the first method)")
    p.add_argument("--export", metavar="DIR", default=None,
                   help="write the plan-method layout's flight-stack files to DIR (needs "
                        "--origin): per UAV a QGroundControl .plan, a QGC WPL 110 "
                        ".waypoints and its timed reference CSV (t, x, y, z, lat, lon, alt) "
                        "of the whole flight (with --launch: from its pad to its landing), "
                        "and report.md/report.png/mission.png validating the flight through "
                        "the executor and the whole mission, export.json last. DIR must be new, "
                        "empty, or hold an earlier export: that export's files are replaced "
                        "(and ones the new export does not write removed); any other "
                        "non-empty folder is refused before any work")
    p.add_argument("--origin", metavar="LAT,LON,ALT", type=origin_arg, default=None,
                   help="WGS-84 latitude and longitude [deg] and altitude [m, AMSL] of the "
                        "local frame's origin (x east, y north, z up; the ground z = 0 "
                        "passes through it), e.g. 47.397742,8.545594,488 or "
                        "-33.8568,151.2153,5; for --export, and to place a --launch file of "
                        "lat,lon pads")
    p.add_argument("--firmware", choices=FIRMWARES, default=None,
                   help="with --export: the autopilot the missions are for (firmwareType, "
                        "row 0 of the .waypoints, its speed and takeoff rules; default px4)")
    p.add_argument("--altitude-frame", choices=ALTITUDE_FRAMES, default=None,
                   help="with --export: 'relative' (default) writes altitudes above each "
                        "UAV's home (MAV_FRAME_GLOBAL_RELATIVE_ALT), 'amsl' absolute ones in "
                        "the datum of --origin ALT (MAV_FRAME_GLOBAL)")
    p.add_argument("--ceiling", metavar="M", type=_CEILING, default=None,
                   help="with --export: the highest altitude [m above the ground] the "
                        "report accepts (default: not checked)")
    p.add_argument("--html", metavar="FILE.html", default=None,
                   help="with --simulate: write a self-contained interactive 3D page "
                        "(plotly, no network) of the plan-method layout's flight, trial 0")
    p.add_argument("--launch", metavar="grid[:SPACING]|FILE.csv", type=launch_arg,
                   default=None,
                   help="fly a ground-to-ground mission from launch pads instead of mid-air "
                        "starts: 'grid' (pads 3 m apart, or d_safe + 2E where wider, below the "
                        "start box), 'grid:SPACING' [m], or a CSV file of pads with a header "
                        "x,y[,z] (local, m) or lat,lon[,alt] (needs --origin); pads closer "
                        "than that spacing, off the ground or fewer than --n are "
                        "refused. Takeoff, transit, hold, return and landing (planner.mission); "
                        "--save-plan then writes the mission, which planner.simulate --plan "
                        "flies")
    p.add_argument("--hold", metavar="S", type=nonnegative_float, default=None,
                   help="with --launch: hold the barrier this long [s] after the threat's "
                        "arrival before returning (default 0)")
    add_show_scale_option(p)
    add_force_option(p)
    return p


def add_show_scale_option(p) -> None:
    """``--show-scale S`` of the Crazyswarm2 files (:mod:`planner.export.crazyswarm`)."""
    p.add_argument("--show-scale", metavar="S", type=ranged_float(1e-3, 1e3), default=None,
                   help="with --export: scale of the Crazyswarm2 trajectories in "
                        "DIR/crazyswarm2/ for an indoor volume: positions S (p - c) about the "
                        "mission's horizontal centre c on the floor, times sqrt(S) t (the "
                        "plan's accelerations, speeds times sqrt(S)), S in [0.001, 1000]; "
                        "default 1. show.skyc "
                        "is always full size")


def launch_arg(text: str):
    """argparse type of ``--launch``: :func:`planner.mission.pads.parse_launch`."""
    import argparse

    from planner.mission.pads import parse_launch

    try:
        return parse_launch(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def origin_arg(text: str):
    """argparse type of ``--origin``: :func:`planner.export.geo.parse_origin`."""
    import argparse

    from planner.export.geo import parse_origin

    try:
        return parse_origin(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def negative_origin(argv: list[str]) -> list[str]:
    """``--origin -33.86,151.21,40`` as ``--origin=-33.86,151.21,40``: argparse would take a
    value starting with ``-`` (a southern latitude) for an option and refuse it."""
    out, k = [], 0
    while k < len(argv):
        if argv[k] == "--origin" and k + 1 < len(argv) and re.match(r"-\.?\d", argv[k + 1]):
            out.append(f"--origin={argv[k + 1]}")
            k += 2
        else:
            out.append(argv[k])
            k += 1
    return out


def checked_outputs(args) -> None:
    output_path("--json", args.json)
    output_path("--plot", args.plot, figure=True)
    if args.save_plan == "-":
        raise UsageError("--save-plan needs a file path, not '-'")
    output_path("--save-plan", args.save_plan)
    methods = args.method or list(METHODS)
    if len(set(methods)) != len(methods):
        raise UsageError(f"--method must not repeat a method, got {', '.join(methods)}")
    if args.plan_method and args.plan_method not in methods:
        raise ValueError(f"--plan-method {args.plan_method} is not among the methods computed "
                         f"({', '.join(methods)})")
    if args.export is not None:
        from planner.export.bundle import check_export_dir

        if args.origin is None:
            raise UsageError("--export needs --origin LAT,LON,ALT (where the local frame's "
                             "origin lies on WGS-84)")
        output_path("--export", args.export, directory=True)
        check_export_dir(args.export, "--export")
    elif args.origin is not None and getattr(args.launch, "kind", None) != "file":
        raise UsageError("--origin places the export on WGS-84: give it with --export DIR")
    for option in ("firmware", "altitude_frame", "ceiling", "show_scale"):
        if getattr(args, option, None) is not None and args.export is None:
            raise UsageError(f"--{option.replace('_', '-')} is a setting of the export: give "
                             "it with --export DIR")
    if args.hold is not None and args.launch is None:
        raise UsageError("--hold is the hold of a mission: give it with --launch")
    if args.html is not None:
        if not args.simulate:
            raise UsageError("--html needs --simulate (the page shows the simulated flight)")
        if args.html == "-":
            raise UsageError("--html needs a file path, not '-'")
        output_path("--html", args.html)
        if not args.html.lower().endswith((".html", ".htm")):
            raise UsageError(f"--html {args.html!r} must end in .html or .htm")


def checked_work(args, sc) -> None:
    """Scenario-dependent checks and the resource guards, before any work."""
    from planner.model import checks
    from planner.resources import check_layout_size, check_run, check_work

    try:
        checks.sigma("sigma", args.sigma, sc.safety_radius)
    except ValueError as exc:  # the scenario's R_s may be what is off, not --sigma
        raise UsageError(f"--{exc} (R_s = the scenario's safety_radius {sc.safety_radius:g} m; "
                         "--sigma is 5 m when not given)") from None
    if args.hold is not None:
        from planner.mission.mission import check_hold

        try:
            check_hold(sc, args.hold, "--hold")
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    spacing = getattr(args.launch, "spacing", None)
    if spacing is not None:
        from planner.mission.pads import check_grid_extent

        try:
            check_grid_extent(args.n, spacing)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    check_layout_size(args.n, args.method or METHODS, force=args.force)
    if args.simulate:  # memory of one batch; work of every batch (online + each layout)
        from baselines.registry import make_law
        from planner.executor.engine import uses_sparse

        sparse = all(uses_sparse(make_law(a), sc, args.n) for a in ("hybrid", "planned-hex"))
        cost = check_run(args.trials, args.n, sc.arrive_steps, force=True,
                         trials_option="--trials", n_option="--n", sparse=sparse)
        check_work((1 + len(args.method or METHODS)) * cost.pair_steps, force=args.force,
                   what=f"--simulate --trials {args.trials} at --n {args.n}: the runs",
                   advice="fewer trials", linear_in=("--trials", args.trials))

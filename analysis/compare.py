"""Heuristic vs optimal: how far is a deployment from the best possible, and why (docs/model.md §6, §8).

Computation returns pandas DataFrames; :mod:`analysis.figures.comparison` draws them.

- :func:`layout_table` — every layout method for each ``N``: union area and coverage against
  the area bound (``N pi R_s^2``, i.e. the 90.69 % ceiling of the Voronoi reference), capture
  probability against its bound, enclosing radius against its lower bound, Voronoi-cell
  efficiency.
- :func:`execution_table` — the paper's online hybrid against planned flight of each layout:
  achieved coverage at ``t_arrive``, deployed count, time of the last hover against the
  makespan lower bound.
- :func:`capture_table` — capture probability of the layouts as ``sigma`` varies, against
  ``1 - exp(-N R_s^2 / (2 sigma^2))``.
- :func:`coverage_time_table` — coverage over time of each executor against the
  coverage-over-time bound (:mod:`planner.bounds.coverage_time`) for the same starts and
  slots; drawn by ``python -m analysis.figures.coverage_time``.

CLI: ``python -m analysis.compare --sizes 5:50:5 --out DIR`` writes the tables (CSV) and
figures (PNG). With ``--scheduler local`` or ``--scheduler tcp://HOST:PORT`` the layout solves
and the execution rows run on a ``dask.distributed`` cluster (one job each, seeded, so the
tables are those of the default run); ``scheduler=`` of the table functions does the same.
"""

from __future__ import annotations

import argparse
import os
import time
from contextlib import nullcontext
from typing import TYPE_CHECKING

import numpy as np

from analysis.compare_execution import (COVERAGE_TIME_ALGORITHMS, EXECUTION_PLANS,
                                        coverage_time_table, execution_table)
from analysis.experiment.scheduler import add_scheduler_options, scheduler_from
from planner.bounds import geometry as bounds
from planner.bounds.floor import capture_max_floor, enclosing_radius_min_floor
from planner.bounds.layout import floor_distance
from planner.cli import (Parser, UsageError, add_force_option, add_scenario_option,
                         nonnegative_int, output_path, positive_float, positive_int, run_main,
                         scenario_from)
from planner.io import write_json
from planner.layouts.base import LayoutInfeasible, Method
from planner.model.geometry import capture_prob, enclosing_radius, voronoi_reference
from planner.model.scenario import Scenario

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["layout_table", "execution_table", "capture_table", "coverage_time_table",
           "COVERAGE_TIME_ALGORITHMS", "EXECUTION_PLANS", "parse_sizes", "format_execution",
           "main"]

#: Most swarm sizes one ``--sizes`` may list.
_MAX_SIZES = 1000


def parse_sizes(text: str) -> list[int]:
    """``"5:50:5"`` (start:stop:step, stop included) or ``"5,10,20"`` (none repeated) ->
    sorted sizes."""
    items = [p.strip() for p in text.split(",")]
    if ":" not in text and any(items) and "" in items:  # "5,,6" or "5,": a slip
        raise ValueError(f"--sizes must not have an empty item, got {text!r}")
    try:
        if ":" in text:
            parts = [int(p) for p in text.split(":")]
            if len(parts) not in (2, 3):
                raise ValueError
        else:
            parts = None
            sizes = [int(p) for p in items if p]
    except ValueError:
        raise ValueError(f"--sizes must look like 5:50:5 or 5,10,20, got {text!r}") from None
    if parts is not None:
        sizes = _size_range(text, *parts)
    if len(sizes) > _MAX_SIZES:
        raise ValueError(f"--sizes {text!r} lists {len(sizes)} sizes, over the cap of "
                         f"{_MAX_SIZES}")
    if not sizes:
        raise ValueError(f"--sizes must list at least one size, got {text!r}")
    if min(sizes) <= 0:
        raise ValueError(f"--sizes must be positive integers, got {text!r}")
    if len(set(sizes)) != len(sizes):  # as every CLI's --sizes (planner.cli.distinct_list)
        raise ValueError(f"--sizes must not repeat a swarm size, got {text!r}")
    return sorted(sizes)


def _size_range(text: str, start: int, stop: int, step: int = 1) -> list[int]:
    """The sizes of ``start:stop:step`` (stop included), or ``ValueError`` saying what is
    wrong with the range."""
    if step <= 0:
        raise ValueError(f"--sizes {text!r}: the step must be a positive integer, got {step}")
    if start > stop:
        raise ValueError(f"--sizes {text!r}: start {start} is above stop {stop}, so the range "
                         "is empty (write start:stop:step with start <= stop)")
    span = range(start, stop + 1, step)
    if len(span) > _MAX_SIZES:
        raise ValueError(f"--sizes {text!r} lists {len(span)} sizes, over the cap of "
                         f"{_MAX_SIZES}")
    return list(span)


def _build_one(args):
    from planner.layouts.build import build_layout

    sc, n, m, sigma, seed, budget = args
    try:
        return build_layout(sc, m, n, sigma=sigma, seed=seed, budget=budget)
    except LayoutInfeasible as exc:
        return exc


def _build_all(sc, items, *, sigma, seed, budget, progress, workers=None, scheduler=None):
    """Layouts for ``items`` ``[(n, Method)]``, NLPs spread over worker processes or, with
    ``scheduler``, a Dask cluster (each solve is seeded, so the result does not depend on the
    number of workers). A grid that cannot hold ``n`` comes back as its
    :class:`LayoutInfeasible`."""
    from concurrent.futures import ProcessPoolExecutor

    jobs = [(sc, n, m, sigma, seed, budget) for n, m in items]
    if scheduler is not None:
        from analysis.experiment.runner import map_chunks

        return map_chunks(_build_one, jobs, scheduler=scheduler, progress=progress,
                          desc="layouts")
    workers = workers or min(os.cpu_count() or 1, 4)
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            it = pool.map(_build_one, jobs)
            out = list(_progress(it, progress, len(jobs), "layouts"))
    else:
        out = list(_progress(map(_build_one, jobs), progress, len(jobs), "layouts"))
    return out


def _progress(it, on: bool, total: int, desc: str):
    if not on:
        return it
    from tqdm import tqdm

    return tqdm(it, total=total, desc=desc, unit="layout")


def layout_table(sizes, *, sigma: float = 5.0, seed: int = 0, budget=None,
                 methods=tuple(Method), scenario: Scenario | None = None,
                 progress: bool = False, scheduler=None):
    """Layouts for every ``N`` and method, with their metrics and bounds.

    Returns
    -------
    table : DataFrame — one row per (n, method); methods the grid cannot hold get
        ``status = "infeasible"`` and NaN metrics
    layouts : dict ``{(n, method_value): Layout}``

    ``scheduler`` (None, ``"local"``, ``"tcp://HOST:PORT"`` or a started
    :class:`~analysis.experiment.scheduler.Scheduler`) runs the solves on a Dask cluster.
    """
    from analysis.voronoi import cell_stats

    sc = scenario or Scenario()
    r = sc.safety_radius
    floor = floor_distance(sc)
    rows, layouts = [], {}
    items = [(n, Method(m)) for n in sizes for m in methods]
    built = _build_all(sc, items, sigma=sigma, seed=seed, budget=budget, progress=progress,
                       scheduler=scheduler)
    for (n, m), lay in zip(items, built):
        ref = voronoi_reference(n, r)
        row = {"n": n, "method": m.value, "voronoi_reference_m2": ref,
               "area_bound_m2": bounds.union_area_max(n, r),
               "capture_bound": bounds.capture_max(n, r, sigma),
               "enclosing_radius_min_m": bounds.enclosing_radius_min(n, r),
               "enclosing_radius_min_floor_m": enclosing_radius_min_floor(n, r, floor),
               "sigma_m": sigma}
        if isinstance(lay, LayoutInfeasible):
            row.update(status="infeasible", note=str(lay))
            rows.append(row)
            continue
        layouts[(n, m.value)] = lay
        summary = {**lay.to_dict(), **lay.metrics(sc, sigma).to_dict()}
        row.update({k: summary[k] for k in ("status", "union_area_m2", "coverage_pct",
                                            "capture_prob", "enclosing_radius_m",
                                            "mean_distance_m", "solve_s")},
                   note="; ".join(lay.notes),
                   voronoi_efficiency=cell_stats(lay.slots_plane, r).total_efficiency)
        rows.append(row)
    import pandas as pd

    table = pd.DataFrame(rows)
    table["area_gap_m2"] = table["area_bound_m2"] - table.get("union_area_m2", np.nan)
    table["radius_over_bound"] = table.get("enclosing_radius_m", np.nan) / \
        table["enclosing_radius_min_m"]
    table["radius_over_floor_bound"] = table.get("enclosing_radius_m", np.nan) / \
        table["enclosing_radius_min_floor_m"]
    return table, layouts


def capture_table(sizes, sigmas, *, seed: int = 0, budget=None,
                  scenario: Scenario | None = None, progress: bool = False,
                  layouts: dict | None = None, scheduler=None) -> pd.DataFrame:
    """Capture probability of ``hex``, ``compact`` and ``capture`` layouts against the bound
    as ``sigma`` varies (``capture`` re-solved for each ``sigma``; ``hex`` and ``compact``
    taken from ``layouts`` ``{(n, method): Layout}`` where given)."""

    sc = scenario or Scenario()
    r = sc.safety_radius
    fixed = dict(layouts or {})
    need = [(n, m) for n in sizes for m in (Method.HEX, Method.COMPACT)
            if (n, m.value) not in fixed]
    for (n, m), lay in zip(need, _build_all(sc, need, sigma=5.0, seed=seed, budget=budget,
                                             progress=False, scheduler=scheduler)):
        fixed[(n, m.value)] = lay
    jobs = [(n, s) for n in sizes for s in sigmas]
    caps = []
    for sigma in sigmas:  # one batch of capture solves per sigma
        caps += _build_all(sc, [(n, Method.CAPTURE) for n in sizes], sigma=sigma, seed=seed,
                           budget=budget, progress=progress, scheduler=scheduler)
    cap_of = {(n, sg): lay for (sg, n), lay in
              zip([(sg, n) for sg in sigmas for n in sizes], caps)}
    rows = []
    for n, sigma in jobs:
        cap = cap_of[(n, sigma)]
        row = {"n": n, "sigma_m": sigma, "capture_bound": bounds.capture_max(n, r, sigma),
               "capture_bound_floor": capture_max_floor(n, r, sigma, floor_distance(sc))}
        for name, lay in (("hex", fixed[(n, "hex")]), ("compact", fixed[(n, "compact")]),
                          ("capture", cap)):
            row[f"{name}_capture"] = capture_prob(lay.slots_plane, r, sigma)
            row[f"{name}_radius_m"] = enclosing_radius(lay.slots_plane, r)
        row["capture_gain_vs_compact"] = row["capture_capture"] - row["compact_capture"]
        # how different the two layouts are: mean distance from each capture slot to the
        # nearest compact slot
        c, k = cap.slots_plane, fixed[(n, "compact")].slots_plane
        row["layout_shift_m"] = float(np.linalg.norm(c[:, None] - k[None], axis=-1)
                                      .min(axis=1).mean())
        rows.append(row)
    import pandas as pd

    return pd.DataFrame(rows)


def _parser():
    p = Parser(
        prog="python -m analysis.compare",
        description="Compare the layouts and their execution (online hybrid vs planned) "
                    "against the coverage, capture and makespan bounds; writes CSV tables "
                    "and PNG figures to --out.")
    p.add_argument("--sizes", type=_sizes, default="5:50:5", help="N values, 5:50:5 or 5,10,20")
    p.add_argument("--sigmas", type=_sigmas, default="1,2,3,5,8,12",
                   help="sigma values [m] for capture vs sigma")
    p.add_argument("--capture-sizes", type=_sizes, default="5,10,20",
                   help="N values for capture vs sigma")
    p.add_argument("--sigma", type=positive_float, default=5.0,
                   help="sigma [m] of the layout table")
    p.add_argument("--trials", type=positive_int, default=10, help="trials per execution row")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="root seed")
    add_scenario_option(p)
    p.add_argument("--out", default="results/compare", help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_scheduler_options(p)
    add_force_option(p)
    return p


def _sizes(text: str) -> list[int]:
    try:
        return parse_sizes(text)
    except ValueError as exc:  # argparse names the option (--sizes or --capture-sizes)
        msg = str(exc).removeprefix("--sizes ")
        raise argparse.ArgumentTypeError(msg.replace("--sizes ", "")) from None


def _sigmas(text: str) -> list[float]:
    values = [positive_float(t) for t in str(text).split(",")] if str(text).strip() else []
    if not values:
        raise argparse.ArgumentTypeError("must list at least one sigma")
    if len(set(values)) != len(values):  # as --sizes: a repeat is a slip, not twice the work
        raise argparse.ArgumentTypeError(f"must not repeat a sigma, got {text!r}")
    return values


def _check_work(args, sc) -> None:
    """sigma against R_s, layout sizes and the execution rows' work, before any work."""
    from planner.model import checks
    from planner.resources import check_layout_size, check_nlp_total, check_run

    for option, values in (("--sigma", [args.sigma]), ("--sigmas", args.sigmas)):
        for v in values:
            try:
                checks.sigma("sigma", v, sc.safety_radius)
            except ValueError as exc:
                raise UsageError(f"{option}: {exc}") from None
    for option, sizes in (("--sizes", args.sizes), ("--capture-sizes", args.capture_sizes)):
        check_layout_size(max(sizes), Method, force=args.force, option=option)
    try:  # every size's compact and capture search, and the capture sweep over sigma
        check_nlp_total({"compact": list(args.sizes),
                         "capture": list(args.sizes) + list(args.capture_sizes)
                         * len(args.sigmas)}, what="--sizes/--capture-sizes")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:  # the largest execution row, and all of them together
        check_run(args.trials, max(args.sizes), sc.arrive_steps, force=True,
                  trials_option="--trials", n_option="--sizes n =")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    runs = 1 + len(EXECUTION_PLANS)  # the online hybrid and each planned layout
    work = runs * sum(args.trials * n * n * sc.arrive_steps for n in args.sizes)
    from planner.resources import check_work

    check_work(work, force=args.force, what="--sizes/--trials: the execution rows",
               advice="fewer sizes or trials", linear_in=("--trials", args.trials))


#: The columns of the execution table :func:`format_execution` prints.
EXECUTION_COLUMNS = ("n", "plan", "coverage_pct", "coverage_bound_pct", "coverage_gap_pct",
                     "deployed", "last_hover_s", "makespan_bound_s", "time_over_bound",
                     "collisions")


def format_execution(ex_df) -> str:
    """The execution table as the CLI prints it: two decimals, "—" where a value is
    undefined (no trial reached it), as the other tables of the project print it."""
    import pandas as pd

    with pd.option_context("display.width", 160, "display.max_rows", 200):
        return ex_df[list(EXECUTION_COLUMNS)].round(2).to_string(index=False, na_rep="—")


def main(argv: list[str] | None = None) -> int:
    return run_main(_parser(), _main, argv)


def _main(args) -> int:
    from analysis.figures import comparison as compare_plots
    from planner.io import atomic_write

    out = output_path("--out", args.out, directory=True)
    sc = scenario_from(args)
    _check_work(args, sc)
    sched = scheduler_from(args)  # checked; started (dask imported) only now
    t0 = time.perf_counter()
    prog = not args.no_progress
    with sched or nullcontext():  # one cluster for the three tables
        lay_df, layouts = layout_table(args.sizes, sigma=args.sigma, seed=args.seed,
                                       scenario=sc, progress=prog, scheduler=sched)
        ex_df = execution_table(layouts, args.sizes, trials=args.trials, seed=args.seed,
                                scenario=sc, progress=prog, scheduler=sched)
        cap_df = capture_table(args.capture_sizes, args.sigmas, seed=args.seed, scenario=sc,
                               progress=prog, layouts=layouts, scheduler=sched)
    files = []
    for name, df in (("layouts.csv", lay_df), ("execution.csv", ex_df),
                     ("capture.csv", cap_df)):
        files.append(atomic_write(out / name, lambda p, df=df: df.to_csv(p, index=False),
                                  suffix=".csv"))
    files.append(write_json(out / "scenario.json", {"scenario": sc.to_dict(),
                                                    "seed": args.seed}))
    files += [compare_plots.plot_coverage(lay_df, ex_df, out / "coverage_vs_n.png",
                                         t_arrive=sc.t_arrive),
              compare_plots.plot_capture(cap_df, out / "capture_vs_sigma.png"),
              compare_plots.plot_makespan(ex_df, out / "makespan_vs_bound.png"),
              compare_plots.plot_gallery(sc, layouts, args.sizes, out / "layout_gallery.png")]
    print(format_execution(ex_df))
    print(f"\nwrote {', '.join(str(f) for f in files)}")
    print(f"wall time {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

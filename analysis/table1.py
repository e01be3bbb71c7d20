"""``python -m analysis.table1`` — reproduce the paper's Table 1 and Figures 9–10 (paper §3.2).

Runs every algorithm at every swarm size for many trials (:func:`analysis.experiment.
run_experiment`, resumable under ``--out``) and prints Table 1 in the paper's layout with our
value and the paper's side by side in every cell (``ours | paper``; ``—`` where the paper
has no value, i.e. the planned rows). Writes to ``--out``:

- ``table1.md`` — the table, the run's configuration and how each column is measured;
- ``table1.csv`` — per cell, our mean and the paper's value of every column;
- ``results.parquet`` / ``results.csv`` — every trial (and ``parts/``, for resuming);
- ``figure10.png`` — area, time, ``log10(violations + 1)`` and collisions against ``N``;
- ``figure9.png`` — ``N = 15``: trajectories and final formation of trial 0 per algorithm.

A cell whose layout cannot be solved (``LayoutInfeasible``, or ``NlpFailure`` of the compact
NLP) does not end the run: its row is marked ``failed`` in every table, the reason is listed
under the tables and in the ``status`` column of ``table1.csv``, and the other cells are
reported as usual. If no cell at all succeeds, the tables are still written and the exit
status is 1.

Ctrl-C stops the workers and prints one line, ``interrupted: N of M chunks stored; rerun the
same command to resume``, with exit status 130; every stored part is whole (the store
validates each part on load, :mod:`analysis.experiment.store`).

Beyond the paper's columns, a second table reports the barrier against the threat's arrival
(time to the full barrier, share of trials that complete it, UAVs and coverage at
``t_arrive``, the fastest threat the barrier stops) and the kinematic audit (largest speed
and step acceleration, lowest altitude, safety-filter overrides). The default algorithms
include the hybrid both behind the safety filter (``hybrid``) and without it
(``hybrid-unfiltered``).

``--scheduler local`` runs the chunks on a ``dask.distributed`` LocalCluster of this machine
(``--dask-workers K`` processes, default one per CPU), ``--scheduler tcp://HOST:PORT`` on an
existing Dask cluster; the rows are those of the default single-machine run, and the store
under ``--out`` is the same (a rerun, with or without Dask, computes only missing chunks).

Every argument is validated before any file is touched; a bad one prints a single
``error: ...`` line on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import platform
import time
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

from analysis.experiment.scheduler import add_scheduler_options, scheduler_from
from analysis.paper import CITATION
from analysis.table1_tables import (compare, failure_note, format_barrier, format_extra,
                                    format_table, label, layout_note, paper_order)
from planner.cli import (Parser, add_scenario_option, distinct_list, nonnegative_int,
                         output_path, positive_int, run_main, scenario_from)
from planner.io import atomic_write, write_text

__all__ = ["main", "compare", "format_table", "format_extra", "format_barrier", "FIGURE9_N",
           "label", "DEFAULT_ALGORITHMS"]

FIGURE9_N = 15  # [UAVs] swarm size of the paper's Figure 9

#: Table 1's default rows: the paper's four, the hybrid without its safety filter, and the
#: two planned executions (registry names, :class:`baselines.registry.Algorithm`).
DEFAULT_ALGORITHMS = ("pure-apf", "pure-pso", "ipso", "hybrid", "hybrid-unfiltered",
                      "planned-compact", "planned-hex")

_NOTES = """\
How each column is measured (docs/model.md §6, state at t_arrive, the threat reaching the plane):
- Time: ours = wall time per trial of the whole simulation, measured as the wall time of a
  vectorised batch of up to 50 trials divided by its size (Python/NumPy; the hybrid rows fly
  the compiled numba kernel, and the first hybrid batch of each worker includes numba's
  import, about 1 s; batches spread over {workers}), plus the per-trial slot assignment of
  the planned rows; the
  one-off layout solve of a planned row is not included (see results `layout_s`). The paper's
  is MATLAB CPU time per trial (AMD R7-4700U): only the trend across N is comparable.
- Area: union of the R_s = 2 m disks of the *deployed* UAVs (hovering within delta_plane of
  the plane), in-plane projection. On-plane area (supplementary table) counts every UAV within
  delta_plane, hovering or not.
- Voronoi: N * 2 sqrt(3) R_s^2; Coverage = Area / Voronoi, at most pi/(2 sqrt 3) = 90.69 %
  for disjoint disks.
- Violations / Collisions: onsets of a pair closer than d_safe = 2 m / d_collide = 0.5 m,
  continuous time (closest approach along each step's straight segments), summed over the run.
- Planned rows (not in the paper): every UAV is given a slot of the layout up front
  (assignment: minimum sum of squared distances) and tracks the straight-line CAPT reference
  to it (tracking law, behind the safety filter).
- Hybrid (no filter): the same hybrid law, flown without the certified safety filter.
- Barrier table: Full barrier = when the last UAV of a trial started hovering (mean over the
  trials where all N did, whose share is the next column); Deployed / Cov. at arrival = UAVs
  hovering on the plane by t_arrive and their union area over the Voronoi reference; Max
  threat speed = (distance from the threat's start to T1) / Full barrier, the fastest threat
  whose arrival finds the barrier complete (mean over the trials that complete it). Max
  speed / accel. / altitude: the executor's kinematic audit, extremes over the run.
- Same start positions for every algorithm at the same (N, trial).
Interpretations where the paper is silent (speed and acceleration limits, thresholds, PSO
fitness, reachability of slots) are those of docs/model.md §2–§6; no parameter was tuned to match the
paper's numbers."""


def _parser() -> argparse.ArgumentParser:
    from baselines.registry import Algorithm

    p = Parser(
        prog="python -m analysis.table1",
        description="Reproduce Table 1 and Figures 9-10 of Zuo et al., Drones 2025 (hybrid "
                    "APF-PSO barrier): every algorithm x swarm size x trials, ours and the "
                    "paper's values side by side. Resumable: rerun with the same --out and "
                    "only missing chunks are computed.")
    p.add_argument("--trials", type=positive_int, default=50, help="trials per cell")
    p.add_argument("--sizes", type=_sizes, default="5,10,15,20,25",
                   help="comma-separated swarm sizes")
    p.add_argument("--algorithms", type=_algorithms, default=",".join(DEFAULT_ALGORITHMS),
                   help="comma-separated algorithms, any of: "
                        + ", ".join(a.value for a in Algorithm))
    p.add_argument("--out", default="results/table1", help="output folder (resumable)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="experiment seed")
    add_scenario_option(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_scheduler_options(p)
    p.add_argument("--force", action="store_true",
                   help="run even when the estimated work is over the cap (memory is always "
                        "checked)")
    return p


def _sizes(text: str) -> tuple[int, ...]:
    return distinct_list(text, "swarm size", positive_int)


def _algorithms(text: str) -> tuple:
    from baselines.registry import parse_algorithm

    def parse(name):
        try:
            return parse_algorithm(name)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return distinct_list(text, "algorithm", parse)


@dataclass(frozen=True)
class _Config:
    trials: int
    sizes: tuple[int, ...]
    algorithms: tuple
    out: Path
    seed: int
    progress: bool
    scenario: object


# -------------------------------------------------------------------------------- figures
def _figure9_results(cfg: _Config) -> dict:
    """Trial 0 of every algorithm at ``N = 15``, re-run with the trajectory recorded (the
    same stream as the experiment's trial 0)."""
    from analysis.experiment.runner import layout_slots, simulate_chunk
    from planner.layouts.base import LayoutInfeasible
    from planner.layouts.nlp import NlpFailure

    scenario = cfg.scenario
    out = {}
    for v in cfg.algorithms:
        slots = None
        if v.planned:
            try:
                slots, _ = layout_slots(v, scenario, FIGURE9_N, cfg.seed,
                                        cache_dir=cfg.out / "parts")
            except (LayoutInfeasible, NlpFailure):
                continue  # no layout at N = 15: the panel is left out
        out[v.value] = simulate_chunk(v, scenario, FIGURE9_N, cfg.seed, 0, 1, slots=slots,
                                      record=True).result
    order = paper_order()
    return dict(sorted(out.items(), key=lambda kv: order[kv[0]]))


def _figure9_job(cfg: _Config) -> Path:
    """Simulate and draw Figure 9 (runs in a side process, beside the other outputs)."""
    from analysis.figures.runs import plot_figure9

    results = _figure9_results(cfg)
    labels = {name: label(name) for name in results}
    return atomic_write(cfg.out / "figure9.png",
                        lambda p: plot_figure9(results, p, labels=labels), suffix=".png")


def _write_outputs(cfg: _Config, results, comp, wall_s: float, workers: str) -> list[Path]:
    from analysis.experiment.runner import cell_means, worker_pool
    from analysis.figures.runs import plot_figure10
    from analysis.paper import table1 as paper_table1

    out = cfg.out
    written = []
    # Figure 9 re-runs one trial per algorithm and draws 3D panels: the slowest output, so
    # it is made in a side process while this one writes the rest.
    with worker_pool(1) as side:
        figure9 = side.submit(_figure9_job, cfg)
        md = "\n\n".join([
            "# Table 1 reproduction",
            f"Paper: {CITATION}. Every cell: **ours | paper** (— : no paper value).",
            f"Trials per cell: {cfg.trials}; seed {cfg.seed}; sizes "
            f"{', '.join(map(str, cfg.sizes))}; run wall time {wall_s:.1f} s on "
            f"{platform.machine()} with {workers}, Python "
            f"{platform.python_version()}; chunks loaded from `parts/`: "
            f"{results.attrs.get('chunks_loaded', 0)}, computed: "
            f"{results.attrs.get('chunks_computed', 0)}.",
            format_table(comp, markdown=True),
            failure_note(comp),
            "Supplementary (ours only; Full deploy: mean over the trials where every UAV "
            "deployed, — if none):",
            format_extra(comp, markdown=True),
            "Barrier before the threat arrives, and kinematic audit (ours only; — where no "
            "trial completed the barrier):",
            format_barrier(comp, markdown=True),
            layout_note(comp),
            _NOTES.format(workers=workers),
        ]) + "\n"
        written.append(write_text(out / "table1.md", md))
        written.append(atomic_write(out / "table1.csv", lambda p: comp.to_csv(p, index=False),
                                    suffix=".csv"))
        ours = cell_means(results)
        ours["time_s"] = ours["wall_s"] + ours["assign_s"]
        written.append(atomic_write(
            out / "figure10.png",
            lambda p: plot_figure10(ours, paper_table1(), p,
                                    labels={a: label(a) for a in ours["algorithm"].unique()}),
            suffix=".png"))
        written.append(figure9.result())
    return written


def main(argv: list[str] | None = None) -> int:
    return run_main(_parser(), _main, argv)


def _write_tables(cfg: _Config, comp, md_head: str) -> list[Path]:
    md = "\n\n".join(x for x in [md_head, format_table(comp, markdown=True),
                                  failure_note(comp)] if x) + "\n"
    return [write_text(cfg.out / "table1.md", md),
            atomic_write(cfg.out / "table1.csv", lambda p: comp.to_csv(p, index=False),
                         suffix=".csv")]


def _check_resources(cfg, force: bool) -> None:
    """Refuse, before any work, a sweep whose chunks would not fit in memory or whose total
    work is over the cap (:mod:`planner.resources`), naming ``--sizes`` and ``--trials``."""
    from planner.resources import check_layout_size, check_nlp_total, check_run, check_work

    steps = cfg.scenario.arrive_steps
    planned = [a.layout_method for a in cfg.algorithms if a.planned]
    if planned:
        check_layout_size(max(cfg.sizes), planned, force=force, option="--sizes")
        check_nlp_total({m: cfg.sizes for m in planned}, what="--sizes")
    for n in cfg.sizes:  # one chunk of at most 50 trials is simulated at a time
        check_run(min(cfg.trials, 50), n, steps, force=True, trials_option="--trials",
                  n_option="--sizes n =")
    per_trial = len(cfg.algorithms) * steps * sum(n * n for n in cfg.sizes)
    # over a day even with --force: never days of chunk claims
    check_work(cfg.trials * per_trial,
               force=force, what=f"--trials {cfg.trials} over --sizes "
               f"{','.join(map(str, cfg.sizes))}", advice="fewer trials or smaller sizes",
               linear_in=("--trials", cfg.trials))


def _main(args) -> int:

    from analysis.experiment.runner import Interrupted, default_workers, run_experiment

    out = output_path("--out", args.out, directory=True)
    cfg = _Config(args.trials, args.sizes, args.algorithms, out, args.seed,
                  not args.no_progress, scenario_from(args))
    _check_resources(cfg, args.force)
    sched = scheduler_from(args)  # checked; started (dask imported) only now
    workers = None if sched else default_workers()
    t0 = time.perf_counter()
    with sched or nullcontext():
        where = sched.describe() if sched else f"{workers} worker process(es)"
        results = run_experiment(cfg.algorithms, cfg.sizes, cfg.trials, cfg.seed,
                                 out_dir=cfg.out, progress=cfg.progress, workers=workers,
                                 scenario=cfg.scenario, on_failure="record", scheduler=sched)
    chunks = results.attrs.get("chunks_loaded", 0) + results.attrs.get("chunks_computed", 0)
    try:
        return _report(cfg, results, t0, where)
    except KeyboardInterrupt:  # while the report is written: every chunk is stored
        raise Interrupted(chunks, chunks) from None


def _report(cfg: _Config, results, t0: float, workers: str) -> int:
    """Print and write the tables and figures of a finished experiment."""
    import sys

    wall = time.perf_counter() - t0
    comp = compare(results)
    print(f"Table 1 — ours | paper ({CITATION}); {cfg.trials} trials per cell, "
          f"seed {cfg.seed}")
    print(format_table(comp))
    note = failure_note(comp)
    if note:
        print(note)
    if len(results) == 0:  # nothing succeeded: the table says why, no figures
        written = _write_tables(cfg, comp, "# Table 1 reproduction\n\nEvery cell failed.")
        for p in written:
            print(f"wrote {p}")
        print(f"error: no cell succeeded ({len(comp)} failed; see {written[0]})",
              file=sys.stderr)
        return 1
    print()
    print("Supplementary (ours only):")
    print(format_extra(comp))
    print()
    print("Barrier before the threat arrives, and kinematic audit (ours only):")
    print(format_barrier(comp))
    written = _write_outputs(cfg, results, comp, wall, workers)
    total = time.perf_counter() - t0
    print()
    print(f"experiment wall time {wall:.1f} s, with figures {total:.1f} s")
    for p in [cfg.out / "results.parquet", cfg.out / "results.csv", cfg.out / "scenario.json",
              *written]:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Safety study: collisions, separation, ground contacts and vehicle limits over many trials,
swarm sizes and start boxes (docs/model.md §6).

``python -m analysis.safety_study --out results/safety`` flies every ``(box, algorithm, N)``
cell for ``--trials`` trials and writes one row per cell to ``safety.csv`` (and
``safety.json``), with a figure ``safety.png`` of the closest approach per cell against
``d_safe`` and ``d_collide``. Boxes: ``paper`` is the scenario's start box (100 x 100 x 50 m
in the paper scenario), ``box20`` a 20 x 20 x 10 m box on the ground under the same
threat.

Everything is counted in continuous time (straight segments between steps); the closest
approach is the smallest pair distance of any two UAVs at any instant of any trial.
"""

from __future__ import annotations

import argparse
import time

from planner.cli import (Parser, UsageError, add_force_option, add_scenario_option, emit,
                         nonnegative_int, output_path, positive_int, run_main, scenario_from)

BOXES = {"paper": None, "box20": ((-10.0, -10.0, 0.0), (10.0, 10.0, 10.0))}
DEFAULT_SIZES = (5, 10, 15, 20, 25, 30, 40, 50, 75, 100)
COLUMNS = ("box", "algorithm", "n", "trials", "safety", "collisions", "violations",
           "ground_contacts", "start_conflicts", "min_pair_m", "max_speed_mps",
           "max_accel_mps2", "min_altitude_m", "filter_brakes_per_trial", "deployed_mean",
           "cpu_s")


def _parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m analysis.safety_study", description=__doc__.split("\n\n")[0],
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", default=",".join(map(str, DEFAULT_SIZES)),
                   help="comma-separated swarm sizes (default %(default)s)")
    p.add_argument("--trials", type=positive_int, default=200,
                   help="trials per cell (default %(default)s)")
    p.add_argument("--chunk", type=positive_int, default=50,
                   help="trials simulated as one batch (memory; default %(default)s)")
    p.add_argument("--boxes", default="paper,box20",
                   help=f"start boxes, of {', '.join(BOXES)} (default %(default)s)")
    p.add_argument("--algorithms", default="hybrid,planned-hex",
                   help="algorithms from the registry (default %(default)s)")
    p.add_argument("--seed", type=nonnegative_int, default=0,
                   help="root seed (default %(default)s)")
    add_scenario_option(p)
    p.add_argument("--out", default=None, help="directory for safety.csv/json/png")
    p.add_argument("--json", default=None, metavar="FILE",
                   help="also write the rows as JSON to FILE ('-' prints only JSON)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_force_option(p)
    return p


def _list(text: str, what: str, parse) -> list:
    items = [t.strip() for t in text.split(",")]
    if items == [""]:
        raise ValueError(f"--{what}: give at least one value")
    if "" in items:  # "5,,6" or "5,": a slip, not the list without it
        raise ValueError(f"--{what}: an empty item in {text!r}")
    out = [parse(t) for t in items]
    if len(set(out)) != len(out):
        raise ValueError(f"--{what}: values repeat")
    return out


def _size(text: str) -> int:
    try:
        return positive_int(text)
    except Exception:
        raise ValueError(f"--sizes: {text!r} is not a positive integer") from None


def _box(text: str) -> str:
    if text not in BOXES:
        raise ValueError(f"--boxes: unknown box {text!r} (boxes: {', '.join(BOXES)})")
    return text


def study(scenario, sizes, trials: int, boxes, algorithms, *, seed: int = 0, chunk: int = 50,
          progress: bool = True) -> list[dict]:
    """One row per ``(box, algorithm, n)`` cell (:data:`COLUMNS`)."""
    from tqdm.auto import tqdm

    rows = []
    cells = [(b, a, n) for b in boxes for a in algorithms for n in sizes]
    bar = tqdm(total=len(cells) * trials, unit="trial", disable=not progress)
    try:  # the bar's line ends before anything else is printed, Ctrl-C's line included
        for box, algorithm, n in cells:
            rows.append(_cell(scenario, box, algorithm, n, trials, seed, chunk, bar))
    finally:
        bar.close()
    return rows


def _cell(scenario, box: str, algorithm, n: int, trials: int, seed: int, chunk: int,
          bar) -> dict:
    """The row of one ``(box, algorithm, n)`` cell, its chunks counted on ``bar``."""
    import numpy as np

    from analysis.experiment.runner import layout_slots, simulate_chunk
    from planner.executor.state import Status

    sc = scenario if BOXES[box] is None else scenario.replace(
        start_low=BOXES[box][0], start_high=BOXES[box][1])
    slots = layout_slots(algorithm, sc, n, seed)[0] if algorithm.planned else None
    acc = dict(collisions=0, violations=0, ground_contacts=0, start_conflicts=0,
               min_pair_m=np.inf, max_speed_mps=0.0, max_accel_mps2=0.0,
               min_altitude_m=np.inf, brakes=0, deployed=0, cpu_s=0.0)
    safety = None
    for lo in range(0, trials, chunk):
        hi = min(trials, lo + chunk)
        r = simulate_chunk(algorithm, sc, n, seed, lo, hi, slots=slots).result
        safety = r.safety
        acc["collisions"] += int(r.collisions.sum())
        acc["violations"] += int(r.violations.sum())
        acc["ground_contacts"] += int(r.ground_contacts.sum())
        acc["start_conflicts"] += int(r.start_conflicts.sum())
        acc["min_pair_m"] = min(acc["min_pair_m"], float(r.min_pair_distance.min()))
        acc["max_speed_mps"] = max(acc["max_speed_mps"], float(r.max_speed_mps.max()))
        acc["max_accel_mps2"] = max(acc["max_accel_mps2"], float(r.max_accel_mps2.max()))
        acc["min_altitude_m"] = min(acc["min_altitude_m"], float(r.min_altitude_m.min()))
        acc["brakes"] += int(r.filter_brakes.sum())
        acc["deployed"] += int((r.status == Status.HOVERING).sum())
        acc["cpu_s"] += float(r.cpu_s)
        bar.update(hi - lo)
    return {"box": box, "algorithm": algorithm.value, "n": n, "trials": trials,
            "safety": bool(safety), "collisions": acc["collisions"],
            "violations": acc["violations"], "ground_contacts": acc["ground_contacts"],
            "start_conflicts": acc["start_conflicts"], "min_pair_m": acc["min_pair_m"],
            "max_speed_mps": acc["max_speed_mps"], "max_accel_mps2": acc["max_accel_mps2"],
            "min_altitude_m": acc["min_altitude_m"],
            "filter_brakes_per_trial": acc["brakes"] / trials,
            "deployed_mean": acc["deployed"] / trials, "cpu_s": acc["cpu_s"]}


def format_rows(rows: list[dict]) -> str:
    head = ("box", "algorithm", "N", "trials", "filter", "coll", "viol", "ground",
            "min pair [m]", "max |v|", "max |a|", "min z [m]", "brakes/trial", "deployed")
    lines = [" | ".join(head), " | ".join("---" for _ in head)]
    for r in rows:
        lines.append(" | ".join(str(x) for x in (
            r["box"], r["algorithm"], r["n"], r["trials"], "on" if r["safety"] else "off",
            r["collisions"], r["violations"], r["ground_contacts"], f"{r['min_pair_m']:.3f}",
            f"{r['max_speed_mps']:.2f}", f"{r['max_accel_mps2']:.2f}",
            f"{r['min_altitude_m']:.3g}", f"{r['filter_brakes_per_trial']:.1f}",
            f"{r['deployed_mean']:.1f}")))
    return "\n".join("| " + ln + " |" for ln in lines)


def plot(rows: list[dict], scenario, path) -> None:
    """Closest approach per cell against ``d_safe`` and ``d_collide``."""
    import matplotlib

    matplotlib.use("Agg")
    from pathlib import Path

    import matplotlib.pyplot as plt

    from planner.io import atomic_write

    boxes = sorted({r["box"] for r in rows}, key=list(BOXES).index)
    fig, axes = plt.subplots(1, len(boxes), figsize=(5.2 * len(boxes), 3.8), squeeze=False,
                             sharey=True)
    for ax, box in zip(axes[0], boxes):
        for alg in dict.fromkeys(r["algorithm"] for r in rows):
            cell = [r for r in rows if r["box"] == box and r["algorithm"] == alg]
            if cell:
                ax.plot([r["n"] for r in cell], [r["min_pair_m"] for r in cell], "o-", zorder=3,
                        ms=4, label=f"{alg} (collisions {sum(r['collisions'] for r in cell)})")
        ax.axhline(scenario.safe_distance, color="k", ls="--", lw=1, label="d_safe", zorder=1)
        ax.axhline(scenario.collide_distance, color="r", ls=":", lw=1, label="d_collide",
                   zorder=1)
        ax.set_title(f"start box: {box}")
        ax.set_xlabel("swarm size N")
        ax.set_ylim(0, None)
        ax.legend(fontsize=8, loc="lower left")
    axes[0][0].set_ylabel("closest approach over all trials [m]")
    fig.tight_layout()
    try:  # a failed write names the figure
        atomic_write(path, lambda p: fig.savefig(p, dpi=120), suffix=Path(path).suffix or ".png")
    finally:
        plt.close(fig)


def _check_work(args, scenario, sizes, boxes, algorithms) -> None:
    """Every box must be a valid scenario, each chunk must fit in memory and (without
    --force) the whole study must stay under the work cap, before any work."""
    from planner.resources import check_layout_size, check_nlp_total, check_run, check_work

    for box in boxes:
        if BOXES[box] is not None:
            try:
                scenario.replace(start_low=BOXES[box][0], start_high=BOXES[box][1])
            except ValueError as exc:
                raise UsageError(f"--boxes {box}: {exc}") from None
    planned = [a.layout_method for a in algorithms if a.planned]
    if planned:
        check_layout_size(max(sizes), planned, force=args.force, option="--sizes")
        check_nlp_total({m: sizes for m in planned}, what="--sizes")
    steps = scenario.arrive_steps
    check_run(min(args.chunk, args.trials), max(sizes), steps, force=True,
              trials_option="--chunk", n_option="--sizes n =")
    check_work(len(boxes) * len(algorithms) * args.trials * sum(n * n for n in sizes) * steps,
               force=args.force, what="--sizes/--trials: the study",
               advice="fewer sizes, trials, boxes or algorithms",
               linear_in=("--trials", args.trials))


def main(argv: list[str] | None = None) -> int:
    return run_main(_parser(), _main, argv)


def _main(args) -> int:
    from baselines.registry import parse_algorithm

    sizes = _list(args.sizes, "sizes", _size)
    boxes = _list(args.boxes, "boxes", _box)
    algorithms = _list(args.algorithms, "algorithms", parse_algorithm)
    out = output_path("--out", args.out, directory=True)
    output_path("--json", args.json)
    scenario = scenario_from(args)
    _check_work(args, scenario, sizes, boxes, algorithms)
    t0 = time.perf_counter()
    rows = study(scenario, sizes, args.trials, boxes, algorithms, seed=args.seed,
                 chunk=args.chunk, progress=not args.no_progress and args.json != "-")
    doc = {"scenario": scenario.to_dict(), "seed": args.seed, "rows": rows,
           "wall_s": time.perf_counter() - t0}
    if out is not None:
        import pandas as pd

        from planner.io import atomic_write, write_json

        out.mkdir(parents=True, exist_ok=True)
        table = pd.DataFrame(rows, columns=COLUMNS)
        atomic_write(out / "safety.csv", lambda p: table.to_csv(p, index=False), suffix=".csv")
        write_json(out / "safety.json", doc)
        plot(rows, scenario, out / "safety.png")
    emit(args.json, doc, lambda: format_rows(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

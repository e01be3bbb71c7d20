"""``python -m analysis.bench`` — executor speed: time per trial and steps per second.

Each case runs the hybrid law over a fixed number of steps (no early stop) on the paper's
scenario, behind the safety filter and without it, and reports the best of ``--repeat`` runs.
The vectorisation gain is the per-trial time of a batch against the single-trial run of the
same ``n`` in the same process; the filter cost is the filtered time over the unfiltered time
of the same case in the same process.
"""

from __future__ import annotations

import argparse
import time

from planner.cli import (Parser, add_scenario_option, emit, output_path, positive_int,
                         run_main, scenario_from)

__all__ = ["main", "bench"]

CASES = ((1, 15), (50, 15), (50, 25), (1, 25), (1, 100), (1, 1000))


def bench(cases=CASES, *, repeat: int = 3, max_pair_work: float = 2e8, scenario=None,
          progress: bool = False) -> list[dict]:
    """Time each ``(batch, n)``; large cases simulate fewer steps (``batch n^2 steps`` capped at
    ``max_pair_work``) and extrapolate to the full horizon (504 steps in the paper's
    scenario)."""
    from tqdm.auto import tqdm

    from planner.executor.engine import run
    from planner.model.rng import trial_rngs
    from planner.model.scenario import Scenario

    sc = scenario or Scenario()
    full = sc.arrive_steps
    rows = []
    for batch, n in tqdm(cases, desc="bench", unit="case", disable=not progress):
        steps = int(min(full, max(10, max_pair_work // (batch * n * n))))
        best = {True: float("inf"), False: float("inf")}
        for r in range(repeat):
            for filtered in (True, False):
                t0 = time.perf_counter()
                run(sc, n, trial_rngs(r, n, batch), horizon_s=steps * sc.dt,
                    stop_when_settled=False, safety_filter=filtered)
                best[filtered] = min(best[filtered], time.perf_counter() - t0)
        rows.append({"batch": batch, "n": n, "steps": steps, "wall_s": best[True],
                     "steps_per_s": steps / best[True],
                     "s_per_trial_full": best[True] / steps * full / batch,
                     "filter_cost": best[True] / best[False]})
    single = {row["n"]: row["s_per_trial_full"] for row in rows if row["batch"] == 1}
    for row in rows:
        ref = single.get(row["n"])
        row["gain_vs_batch1"] = (ref / row["s_per_trial_full"] if ref and row["batch"] > 1
                                 else None)
    return rows


def format_rows(rows: list[dict], full_steps: int = 504) -> str:
    head = (f"{'batch':>5s} {'n':>5s} {'steps':>5s} {'wall s':>8s} {'steps/s':>9s} "
            f"{f's/trial ({full_steps} steps)':>20s} {'gain vs batch 1':>16s} "
            f"{'filter cost':>12s}")
    lines = [head, "-" * len(head)]
    for r in rows:
        gain = f"{r['gain_vs_batch1']:.1f}x" if r["gain_vs_batch1"] else "—"
        lines.append(f"{r['batch']:5d} {r['n']:5d} {r['steps']:5d} {r['wall_s']:8.3f} "
                     f"{r['steps_per_s']:9.1f} {r['s_per_trial_full']:20.4f} {gain:>16s} "
                     f"{r['filter_cost']:11.2f}x")
    return "\n".join(lines)


def _parser() -> Parser:
    p = Parser(prog="python -m analysis.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=_repeat, default=3,
                   help=f"runs per case, best kept (1 .. {MAX_REPEAT})")
    add_scenario_option(p)
    p.add_argument("--json", metavar="PATH", help="write the rows as JSON ('-' = stdout)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


#: Most repeats: each is every case twice (filtered and not), about a minute.
MAX_REPEAT = 50


def _repeat(text: str) -> int:
    value = positive_int(text)
    if value > MAX_REPEAT:
        raise argparse.ArgumentTypeError(f"must be <= {MAX_REPEAT}, got {value}")
    return value


def main(argv: list[str] | None = None) -> int:
    return run_main(_parser(), _main, argv)


def _main(args) -> int:
    output_path("--json", args.json)
    sc = scenario_from(args)
    from planner.resources import check_run

    for batch, n in CASES:  # each case runs at most max_pair_work pair-steps: memory only
        check_run(batch, n, sc.arrive_steps, force=True, trials_option="batch", n_option="n")
    rows = bench(repeat=args.repeat, scenario=sc, progress=not args.no_progress)
    doc = {"scenario": sc.to_dict(), "repeat": args.repeat, "rows": rows}
    emit(args.json, doc, lambda: format_rows(rows, sc.arrive_steps))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

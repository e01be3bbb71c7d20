"""``python -m analysis.records_check`` — does the default ``compact`` search reach the
best-known circles-in-a-circle packings (docs/model.md §8.3, §8.5)?

For every ``n`` and seed it runs ``planner.layouts.nlp.solve_compact`` with the layout
stream of the seed (``planner.model.rng.layout_rng``) and the default count-based budget (or
the one given), and compares the enclosing ratio ``R / r`` with the record of
:mod:`planner.layouts.records`. It prints per ``n`` the worst ratio over the seeds, the
record, the worst relative gap, the time per solve and the IPOPT starts (``--rows``: also
every cell), and exits with 1 if any gap exceeds ``--tol``.

The records are about disks anywhere in the plane. ``--floor D`` solves the planner's own
problem instead: every centre at or above a line ``D r`` below ``T1`` (``--floor default``:
the default scenario's minimum-altitude line, which binds from about n = 37). The records do
not apply there (a floor can only raise the radius); each row is compared with the certified
bound above the floor (:func:`planner.bounds.floor.enclosing_radius_min_floor`, docs/model.md
§8.6) and with the record, and the run exits with 1 if a layout beats its bound.
"""

from __future__ import annotations

import time

from planner.cli import (Parser, emit, output_path, positive_int, ranged_float, ranged_int,
                         run_main)

__all__ = ["main", "check_records"]


def floor_halfplane(floor):
    """``(halfplane, D)`` for ``r = 1`` of a ``--floor`` value: ``None`` (no floor),
    ``"default"`` (the default scenario's line, exactly as the planner scales it) or a
    distance ``D >= 0`` [r] below ``T1``."""
    import numpy as np

    if floor is None:
        return None, None
    if floor == "default":
        from planner.bounds.layout import floor_distance
        from planner.layouts.base import altitude_halfplane
        from planner.model.scenario import Scenario

        sc = Scenario()
        g, h = altitude_halfplane(sc)
        return (g, h / sc.safety_radius), floor_distance(sc) / sc.safety_radius
    return (np.array([0.0, 1.0]), -float(floor)), float(floor)


def check_records(ns, seeds, *, budget=None, progress: bool = False,
                  floor=None) -> list[dict]:
    """One row per ``(n, seed)``: ratio, record, relative gap, wall time, starts, hops;
    with ``floor`` (:func:`floor_halfplane`) also the bound above it and the gap to it."""
    from tqdm.auto import tqdm

    from planner.bounds.floor import enclosing_radius_min_floor
    from planner.layouts import nlp
    from planner.layouts.records import RECORDS
    from planner.model.rng import layout_rng

    halfplane, depth = floor_halfplane(floor)
    rows = []
    jobs = [(n, s) for n in ns for s in seeds]
    for n, s in tqdm(jobs, desc="records", unit="solve", disable=not progress):
        t0 = time.perf_counter()
        res = nlp.solve_compact(n, 1.0, rng=layout_rng(s, n), budget=budget,
                                halfplane=halfplane)
        wall = time.perf_counter() - t0
        row = {"n": n, "seed": s, "ratio": res.objective, "record": RECORDS[n],
               "gap": res.objective / RECORDS[n] - 1.0, "time_s": wall,
               "starts": res.starts, "hops": res.hops, "status": res.status}
        if depth is not None:
            bound = enclosing_radius_min_floor(n, 1.0, depth)
            row.update(floor_r=depth, bound=bound, gap_to_bound=res.objective / bound - 1.0)
        rows.append(row)
    return rows


def summarise(rows: list[dict]) -> list[dict]:
    """Per ``n``: worst ratio and gap over the seeds, mean and max time, mean starts."""
    out = []
    for n in sorted({r["n"] for r in rows}):
        mine = [r for r in rows if r["n"] == n]
        worst = max(mine, key=lambda r: r["gap"])
        times = [r["time_s"] for r in mine]
        out.append({"n": n, "ratio": worst["ratio"], "record": worst["record"],
                    "gap": worst["gap"], "worst_seed": worst["seed"],
                    "time_mean_s": sum(times) / len(times), "time_max_s": max(times),
                    "starts_mean": sum(r["starts"] for r in mine) / len(mine),
                    "seeds": len(mine)})
        if "bound" in worst:
            out[-1].update(bound=worst["bound"], gap_to_bound=worst["gap_to_bound"],
                           beats_bound=any(r["ratio"] < r["bound"] for r in mine))
    return out


def format_summary(summary: list[dict], tol: float) -> str:
    floor = bool(summary) and "bound" in summary[0]
    head = (f"{'n':>3s} {'ratio':>12s} {'record':>12s} {'worst gap':>10s} "
            + (f"{'floor bound':>12s} {'to bound':>9s} " if floor else "")
            + f"{'seed':>4s} {'mean s':>7s} {'max s':>7s} {'starts':>6s}")
    lines = [head, "-" * len(head)]
    for r in summary:
        if floor:  # the record does not apply above a floor; a beaten bound is a defect
            flag = "  BEATS THE BOUND" if r["beats_bound"] else ""
        else:
            flag = "" if r["gap"] <= tol else "  MISSED"
        lines.append(f"{r['n']:3d} {r['ratio']:12.8f} {r['record']:12.8f} {r['gap']:10.2e} "
                     + (f"{r['bound']:12.8f} {r['gap_to_bound']:9.2e} " if floor else "")
                     + f"{r['worst_seed']:4d} {r['time_mean_s']:7.2f} {r['time_max_s']:7.2f} "
                     f"{r['starts_mean']:6.1f}{flag}")
    return "\n".join(lines)


def format_rows(rows: list[dict], tol: float) -> str:
    """One line per ``(n, seed)``: gap, wall time, IPOPT starts and hops."""
    head = (f"{'n':>3s} {'seed':>4s} {'ratio':>12s} {'gap':>10s} {'time s':>7s} "
            f"{'starts':>6s} {'hops':>5s}")
    lines = [head, "-" * len(head)]
    for r in rows:
        flag = "" if r["gap"] <= tol else "  MISSED"
        lines.append(f"{r['n']:3d} {r['seed']:4d} {r['ratio']:12.8f} {r['gap']:10.2e} "
                     f"{r['time_s']:7.1f} {r['starts']:6d} {r['hops']:5d}{flag}")
    return "\n".join(lines)


def _range(text: str) -> range:
    """``a:b`` (Python half-open) or a single integer."""
    import argparse

    try:
        if ":" in text:
            a, b = (int(x, 10) for x in text.split(":", 1))
        else:
            a = int(text, 10)
            b = a + 1
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be 'a:b' or an integer, got {text!r}") from None
    if a < 0 or b <= a:
        raise argparse.ArgumentTypeError(f"must be a non-empty range of integers >= 0, "
                                         f"got {text!r}")
    return range(a, b)


#: [s] the quickest search of one (n, seed) cell (n <= 3 on a 2-core machine: 15 in 1.5 s)
SOLVE_S_MIN = 0.1
#: Most (n, seed) searches one run may hold: a day of the quickest
MAX_SOLVES = int(86400 / SOLVE_S_MIN)
#: Most basin hops per chain: a day of IPOPT solves of at least 0.1 s each (a chain also ends
#: after its patience of hops without a new record, usually long before)
MAX_HOPS = int(86400 / SOLVE_S_MIN)


def _floor(text: str):
    """argparse type: ``default`` or a distance in ``[0, 1e6]`` [r]."""
    return "default" if text == "default" else ranged_float(0.0, 1e6)(text)


def _parser() -> Parser:
    p = Parser(prog="python -m analysis.records_check",
               description="Does the default compact search reach the best-known "
                           "circles-in-a-circle packings (docs/model.md §8.3, §8.5)?")
    p.add_argument("--min-n", type=positive_int, default=1, help="smallest n")
    p.add_argument("--max-n", type=positive_int, default=50, help="largest n (records: <= 50)")
    p.add_argument("--seeds", type=_range, default="0:5", metavar="A:B",
                   help="root seeds, a half-open range a:b")
    p.add_argument("--hops", type=ranged_int(0, MAX_HOPS), default=None,
                   help=f"basin hops per chain, at most {MAX_HOPS} (None: the default "
                        "budget's for n)")
    p.add_argument("--tol", type=ranged_float(0.0, 1.0, low_open=True), default=1e-4,
                   help="largest relative gap that passes, in (0, 1] (not with --floor)")
    p.add_argument("--floor", type=_floor, default=None, metavar="D",
                   help="solve above a line D r below T1, or the stock scenario's "
                        "minimum-altitude line with D = 'default', and compare with the bound "
                        "above it as well as the record (which is for disks anywhere)")
    p.add_argument("--json", metavar="PATH", help="write rows and summary as JSON ('-' = stdout)")
    p.add_argument("--rows", action="store_true", help="also print one line per (n, seed)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    return run_main(_parser(), _main, argv)


def _main(args) -> int:
    from planner.layouts.records import RECORDS

    output_path("--json", args.json)
    if args.min_n > args.max_n:
        raise ValueError(f"--min-n {args.min_n} must be <= --max-n {args.max_n}")
    ns = list(range(args.min_n, args.max_n + 1))
    missing = [n for n in ns if n not in RECORDS]
    if missing:
        raise ValueError(f"--max-n: no record for n = {missing} (the table covers 1 .. 50)")
    jobs = len(ns) * (args.seeds.stop - args.seeds.start)  # len() overflows over 2**63
    if jobs > MAX_SOLVES:
        raise ValueError(f"--seeds {args.seeds.start}:{args.seeds.stop}: {jobs} searches at "
                         f">= {SOLVE_S_MIN:g} s each would take over a day; at most "
                         f"{MAX_SOLVES // len(ns)} seeds for n = {ns[0]} .. {ns[-1]}")
    from planner.layouts.nlp import SearchBudget

    budget = SearchBudget(hops=args.hops)
    t0 = time.perf_counter()
    rows = check_records(ns, list(args.seeds), budget=budget, progress=not args.no_progress,
                         floor=args.floor)
    total = time.perf_counter() - t0
    summary = summarise(rows)
    worst = max(summary, key=lambda r: r["gap"])
    doc = {"seeds": list(args.seeds), "tol": args.tol, "hops": args.hops, "total_s": total,
           "floor": args.floor, "worst_gap": worst["gap"], "worst_n": worst["n"],
           "summary": summary, "rows": rows}
    emit(args.json, doc, lambda: (format_rows(rows, args.tol) + "\n\n" if args.rows else "")
         + format_summary(summary, args.tol)
         + f"\n\nworst gap {worst['gap']:.2e} at n = {worst['n']}; "
           f"total {total:.0f} s for {len(rows)} solves")
    if args.floor is not None:
        return 1 if any(r["beats_bound"] for r in summary) else 0
    return 0 if all(r["gap"] <= args.tol for r in summary) else 1


if __name__ == "__main__":
    raise SystemExit(main())

"""``python -m analysis.nlp_scale`` — how far up in N the compact and capture NLPs go.

For each size of ``--compact-n`` and ``--capture-n`` the default layout search
(:func:`planner.layouts.nlp.solve_compact` / ``solve_capture`` as ``build_layout`` calls
them, the scenario's ground constraint included) is run once and timed. From ``n = 201``
the NLPs constrain near pairs only, in trust-region rounds (docs/model.md §8.5). Reported
per row: the wall time of the search, IPOPT solves and iterations, the status, and the
layout's quality against independent yardsticks -- for ``compact`` the enclosing radius
against the hex layout's and against the density bound ``R / r >= sqrt(n sqrt(12) / pi)``
(no packing is denser than the hexagonal lattice), for ``capture`` the capture probability
against the hex layout's -- and the closest pair over ``2 R_s`` from
``scipy.spatial.distance.pdist`` (>= 1: feasible). Writes ``nlp_scale.csv``,
``nlp_scale.json`` and ``nlp_scale.png`` (time against N with the size caps of
:data:`planner.resources.MAX_NLP_N` and the one-minute line, and the quality ratios).

The layouts are deterministic (the same seed gives the same slots on any machine); the wall
times are what this study measures, so they change with the machine and its load. Sizes
above the caps need ``--force``.
"""

from __future__ import annotations

import argparse
import math
import time

from planner.cli import (Parser, add_force_option, add_scenario_option, distinct_list,
                         nonnegative_int, output_path, positive_float, positive_int, run_main,
                         scenario_from)

__all__ = ["main", "study", "plot"]


def _size(text: str) -> int:
    """argparse type: a layout size >= 2."""
    n = positive_int(text)
    if n < 2:
        raise argparse.ArgumentTypeError(f"must be >= 2, got {n}")
    return n


def _sizes(text: str) -> list[int]:
    """argparse type: distinct layout sizes >= 2, comma-separated (may be empty)."""
    return sorted(distinct_list(text, "size", _size, allow_empty=True))


def study(scenario, sizes: dict[str, list[int]], *, seed: int = 0, sigma: float = 5.0,
          progress: bool = False):
    """One row per (method, n): see the module docstring."""
    import numpy as np
    import pandas as pd
    from scipy.spatial.distance import pdist

    from planner.layouts import nlp
    from planner.layouts.base import altitude_halfplane
    from planner.layouts.lattice import hex_layout
    from planner.layouts.seeds import NEAR_PAIRS_FROM_N
    from planner.model.geometry import capture_prob
    from planner.model.rng import layout_rng

    r = scenario.safety_radius
    cells = [(m, n) for m in ("compact", "capture") for n in sizes.get(m, [])]
    if progress:
        from tqdm import tqdm

        cells = tqdm(cells, desc="NLP sizes", unit="layout")
    rows = []
    for method, n in cells:
        hex_slots = hex_layout(scenario, n).slots_plane
        hp, rng = altitude_halfplane(scenario), layout_rng(seed, n)
        t0 = time.perf_counter()
        if method == "compact":
            res = nlp.solve_compact(n, r, rng=rng, halfplane=hp)
        else:
            res = nlp.solve_capture(n, r, sigma, rng=rng, halfplane=hp)
        wall = time.perf_counter() - t0
        slots = res.slots
        row = {"method": method, "n": n, "near_pairs": n >= NEAR_PAIRS_FROM_N, "wall_s": wall,
               "solves": res.starts, "iterations": res.iterations, "hops": res.hops,
               "status": res.status, "success": res.success,
               "closest_over_2r": float(pdist(slots).min()) / (2.0 * r)}
        if method == "compact":
            radius = float(np.max(np.linalg.norm(slots, axis=1))) + r
            hex_radius = float(np.max(np.linalg.norm(hex_slots, axis=1))) + r
            row.update(ratio=radius / r, hex_ratio=hex_radius / r,
                       density_bound=math.sqrt(n * math.sqrt(12.0) / math.pi))
        else:
            row.update(capture=capture_prob(slots, r, sigma),
                       hex_capture=capture_prob(hex_slots, r, sigma), sigma_m=sigma)
        rows.append(row)
    return pd.DataFrame(rows)


def plot(df, path, *, caps: dict[str, int]):
    """(a) search time against N with the size caps and one minute; (b) compact radius over
    the density bound and over the hex layout's; (c) capture over the hex layout's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analysis.figures.runs import save

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    colours = {"compact": "tab:blue", "capture": "tab:orange"}
    ax = axes[0]
    for method, part in df.groupby("method"):
        ax.plot(part["n"], part["wall_s"], "o-", color=colours[method], label=method)
        if method in caps:
            ax.axvline(caps[method], color=colours[method], ls=":", lw=1.2,
                       label=f"{method} cap (n = {caps[method]})")
    ax.axhline(60.0, color="grey", ls="--", lw=1, label="one minute")
    from planner.layouts.seeds import NEAR_PAIRS_FROM_N

    ax.axvline(NEAR_PAIRS_FROM_N - 0.5, color="black", lw=0.8, alpha=0.5,
               label=f"near pairs from N = {NEAR_PAIRS_FROM_N}")
    ax.set_xlabel("N (slots)")
    ax.set_ylabel("wall time of the default search [s]")
    ax.set_title("(a) one layout search, this machine", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    compact = df[df["method"] == "compact"]
    ax = axes[1]
    if len(compact):
        ax.plot(compact["n"], compact["ratio"] / compact["density_bound"], "o-",
                color="tab:blue", label="compact R / density bound")
        ax.plot(compact["n"], compact["hex_ratio"] / compact["density_bound"], "s--",
                color="grey", label="hex R / density bound")
        ax.legend(fontsize=7)
    ax.axhline(1.0, color="black", lw=0.8)
    ax.set_xlabel("N (slots)")
    ax.set_ylabel("enclosing radius / lower bound [-]")
    ax.set_title("(b) compact: enclosing radius (ground constraint on)", fontsize=9)
    capture = df[df["method"] == "capture"]
    ax = axes[2]
    if len(capture):
        ax.plot(capture["n"], capture["capture"], "o-", color="tab:orange", label="capture")
        ax.plot(capture["n"], capture["hex_capture"], "s--", color="grey", label="hex")
        ax.legend(fontsize=7, title="flat in N: the inner disks hold the mass",
                  title_fontsize=7)
        ax.set_title(f"(c) capture probability, sigma = {capture['sigma_m'].iloc[0]:g} m",
                     fontsize=9)
    ax.set_xlabel("N (slots)")
    ax.set_ylabel("capture probability [-]")
    fig.suptitle("Compact and capture NLPs by size: all pairs up to N = 200, near pairs "
                 "in trust-region rounds above", fontsize=10)
    fig.tight_layout()
    return save(fig, path)


def _parser():
    p = Parser(prog="python -m analysis.nlp_scale",
               description="Time the default compact and capture layout searches over N "
                           "(near-pair NLPs from N = 201) and compare the layouts with the "
                           "hex layout and the density bound.")
    p.add_argument("--compact-n", type=_sizes, default="250,300,400,500,600,700,800,900",
                   help="compact sizes (comma-separated; empty: none)")
    p.add_argument("--capture-n", type=_sizes, default="250,300,400,500,600,800",
                   help="capture sizes (comma-separated; empty: none)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="layout seed")
    p.add_argument("--sigma", type=positive_float, default=5.0,
                   help="sigma [m] of the threat's crossing point, for capture")
    p.add_argument("--out", default="results/nlp_scale", help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_scenario_option(p)
    add_force_option(p)
    return p


def main(argv: list[str] | None = None) -> int:
    return run_main(_parser(), _main, argv)


def _main(args) -> int:
    from planner.io import atomic_write, write_json
    from planner.resources import MAX_NLP_N, check_layout_size, check_nlp_total

    out = output_path("--out", args.out, directory=True)
    sc = scenario_from(args)
    sizes = {"compact": args.compact_n, "capture": args.capture_n}
    if not args.compact_n and not args.capture_n:
        raise ValueError("--compact-n/--capture-n: give at least one size")
    for method, ns in sizes.items():
        for n in ns:
            check_layout_size(n, [method], force=args.force,
                              option=f"--{method}-n")
    check_nlp_total(sizes, what="--compact-n/--capture-n")
    from planner.model import checks

    checks.sigma("--sigma", args.sigma, sc.safety_radius)
    t0 = time.perf_counter()
    df = study(sc, sizes, seed=args.seed, sigma=args.sigma, progress=not args.no_progress)
    files = [atomic_write(out / "nlp_scale.csv", lambda p: df.to_csv(p, index=False),
                          suffix=".csv"),
             write_json(out / "nlp_scale.json", {"scenario": sc.to_dict(), "seed": args.seed,
                                                 "caps": dict(MAX_NLP_N),
                                                 "rows": df.to_dict(orient="records")}),
             plot(df, out / "nlp_scale.png", caps=dict(MAX_NLP_N))]
    print(df.round(4).to_string(index=False))
    print(f"\nwrote {', '.join(str(f) for f in files)}\nwall time "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

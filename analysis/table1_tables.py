"""The tables of ``python -m analysis.table1`` (paper §3.2, Table 1): our cell means beside
the paper's values (:func:`compare`) and their text and Markdown renderings.

:func:`compare`, :func:`format_table`, :func:`format_extra`, :func:`format_barrier`,
:func:`label` and :func:`failure_note` are importable from :mod:`analysis.table1` as well.
"""

from __future__ import annotations

import math

__all__ = ["compare", "format_table", "format_extra", "format_barrier", "label",
           "paper_order", "failure_note", "layout_note"]

# (header, our column, paper column, our decimals, the paper's published decimals)
_COLUMNS = (
    ("Time (s)", "time_s", "time_s", 3, 2),
    ("Area (m²)", "defense_area_m2", "area_m2", 2, 2),
    ("Voronoi (m²)", "voronoi_reference_m2", "voronoi_m2", 2, 2),
    ("Coverage (%)", "coverage_pct", "coverage_pct", 1, 1),
    ("Violations", "violations", "violations", 2, 2),
    ("Collisions", "collisions", "collisions", 2, 2),
)

# Supplementary columns (ours only): (header, column, decimals)
_EXTRA = (
    ("On-plane area (m²)", "on_plane_area_m2", 2),
    ("On-plane cov. (%)", "on_plane_coverage_pct", 1),
    ("Deployed", "deployed", 2),
    ("Holding", "holding", 2),
    ("Min pair dist. (m)", "min_pair_distance_m", 3),
    ("Full deploy (s)", "deployment_time_s", 2),
    ("Encl. radius (m)", "enclosing_radius_m", 2),
    ("CPU (s)", "cpu_s", 3),
)

# The barrier against the threat's arrival, and the kinematic audit (ours only):
# (header, column, decimals); "full_barrier_pct" is computed per cell in compare()
_BARRIER = (
    ("Full barrier (s)", "time_to_full_barrier_s", 2),
    ("Full barrier (% trials)", "full_barrier_pct", 0),
    ("Deployed at arrival", "deployed_at_arrival", 2),
    ("Cov. at arrival (%)", "coverage_at_arrival_pct", 1),
    ("Max threat speed (m/s)", "max_threat_speed_mps", 1),
    ("Max speed (m/s)", "max_speed_mps", 2),
    ("Max accel. (m/s²)", "max_accel_mps2", 2),
    ("Min altitude (m)", "min_altitude_m", 2),
    ("Filter brakes", "filter_brakes", 1),
)



def label(name: str) -> str:
    """Display name of an algorithm (its registry label)."""
    from baselines.registry import parse_algorithm

    return parse_algorithm(name).label


def paper_order() -> dict:
    """Position of each algorithm in the tables (the registry's order)."""
    from baselines.registry import Algorithm

    return {a.value: i for i, a in enumerate(Algorithm)}


def compare(results, failed=None):
    """Per cell: our means (``ours_<col>``) and the paper's values (``paper_<col>``, NaN where
    the paper has none), rows in the paper's order (a DataFrame). ``status`` is ``"ok"``, or
    ``"failed: <reason>"`` for a cell of ``failed`` (``(algorithm, n, reason)`` triples,
    default ``results.attrs["failed"]``), whose values are NaN."""
    import pandas as pd

    from analysis.paper import table1 as paper_table1

    failed = list(results.attrs.get("failed", []) if failed is None else failed)
    paper = paper_table1()
    rows = _our_rows(results, paper) if len(results) else []
    for name, n, reason in failed:
        p = paper[(paper["algorithm"] == name) & (paper["n"] == n)]
        row = {"algorithm": name, "n": int(n), "trials": 0, "status": f"failed: {reason}"}
        for _, _col, pcol, *_d in _COLUMNS:
            row[f"ours_{pcol}"] = math.nan
            row[f"paper_{pcol}"] = float(p[pcol].iloc[0]) if len(p) else math.nan
        for _, col, _d in _EXTRA + _BARRIER:
            row[f"ours_{col}"] = math.nan
        row["ours_layout_s"] = math.nan
        rows.append(row)
    comp = pd.DataFrame(rows, columns=list(rows[0]) if rows else ["algorithm", "n", "status"])
    if rows:
        order = paper_order()
        comp = (comp.assign(_o=comp["algorithm"].map(order)).sort_values(["_o", "n"],
                                                                         kind="stable")
                .drop(columns="_o").reset_index(drop=True))
    return comp


def _failed(comp) -> list[bool]:
    return [str(s).startswith("failed") for s in comp.get("status", [""] * len(comp))]


def _our_rows(results, paper) -> list[dict]:
    from analysis.experiment.runner import cell_means

    ours = cell_means(results)
    ours["time_s"] = ours["wall_s"] + ours["assign_s"]
    if "time_to_full_barrier_s" in results:
        full = (results.assign(_f=results["time_to_full_barrier_s"].notna())
                .groupby(["algorithm", "n"], sort=False)["_f"].mean() * 100)
        ours["full_barrier_pct"] = [float(full[(a, n)])
                                    for a, n in zip(ours["algorithm"], ours["n"])]
    counts = results.groupby(["algorithm", "n"]).size()
    rows = []
    ours = ours.assign(_o=ours["algorithm"].map(paper_order())).sort_values(["_o", "n"])
    for _, r in ours.iterrows():
        p = paper[(paper["algorithm"] == r["algorithm"]) & (paper["n"] == r["n"])]
        row = {"algorithm": r["algorithm"], "n": int(r["n"]),
               "trials": int(counts[(r["algorithm"], r["n"])]), "status": "ok"}
        for _, col, pcol, *_d in _COLUMNS:
            row[f"ours_{pcol}"] = float(r[col])
            row[f"paper_{pcol}"] = float(p[pcol].iloc[0]) if len(p) else math.nan
        for _, col, _d in _EXTRA:
            row[f"ours_{col}"] = float(r[col])
        for _, col, _d in _BARRIER:
            row[f"ours_{col}"] = float(r[col]) if col in r.index else math.nan
        row["ours_layout_s"] = float(r["layout_s"])
        rows.append(row)
    return rows


def _fmt(value: float, decimals: int) -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value:.{decimals}f}"


def format_table(comp, *, markdown: bool = False) -> str:
    """Table 1 in the paper's layout, ``ours | paper`` in every cell (the paper's values
    with their published decimals; ``—`` where the paper has no value)."""
    header = ["Algorithm", "N"] + [h for h, *_ in _COLUMNS]
    bad = _failed(comp)
    ours = {pcol: ["failed" if f else _fmt(v, d) for v, f in zip(comp[f"ours_{pcol}"], bad)]
            for _, _c, pcol, d, _p in _COLUMNS}
    theirs = {pcol: [_fmt(v, d) for v in comp[f"paper_{pcol}"]]
              for _, _c, pcol, _d, d in _COLUMNS}
    body = []
    for i, (_, r) in enumerate(comp.iterrows()):
        cells = [label(r["algorithm"]), str(r["n"])]
        for _, _col, pcol, *_d in _COLUMNS:
            wo = 0 if markdown else max(map(len, ours[pcol]))
            wp = 0 if markdown else max(map(len, theirs[pcol]))
            cells.append(f"{ours[pcol][i].rjust(wo)} | {theirs[pcol][i].ljust(wp)}")
        body.append(cells)
    return _render(header, body, markdown)


def format_extra(comp, *, markdown: bool = False) -> str:
    """Supplementary per-cell means (ours only)."""
    header = ["Algorithm", "N"] + [h for h, *_ in _EXTRA]
    body = [[label(r["algorithm"]), str(r["n"])]
            + ["failed" if f else _fmt(r[f"ours_{c}"], d) for _, c, d in _EXTRA]
            for f, (_, r) in zip(_failed(comp), comp.iterrows())]
    return _render(header, body, markdown)


def format_barrier(comp, *, markdown: bool = False) -> str:
    """The barrier against the threat's arrival and the kinematic audit, per cell (ours)."""
    header = ["Algorithm", "N"] + [h for h, *_ in _BARRIER]
    body = [[label(r["algorithm"]), str(r["n"])]
            + ["failed" if f else _fmt(r[f"ours_{c}"], d) for _, c, d in _BARRIER]
            for f, (_, r) in zip(_failed(comp), comp.iterrows())]
    return _render(header, body, markdown)


def _render(header, body, markdown: bool) -> str:
    if markdown:
        esc = [[c.replace("|", "\\|") for c in row] for row in body]
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(row) + " |" for row in esc]
        return "\n".join(lines)
    widths = [max([len(h)] + [len(row[i]) for row in body]) for i, h in enumerate(header)]
    line = lambda cells: "  ".join(c.rjust(w) if i else c.ljust(w)  # noqa: E731
                                   for i, (c, w) in enumerate(zip(cells, widths)))
    return "\n".join([line(header), "  ".join("-" * w for w in widths)]
                     + [line(row) for row in body])


def failure_note(comp) -> str:
    """One line per failed cell and its reason ("" when every cell succeeded)."""
    lines = [f"- {label(r['algorithm'])} N={r['n']}: {str(r['status']).removeprefix('failed: ')}"
             for f, (_, r) in zip(_failed(comp), comp.iterrows()) if f]
    return "Failed cells (no trials; marked failed above):\n" + "\n".join(lines) if lines else ""


def layout_note(comp) -> str:
    """The one-off layout solve time of each planned cell ("" when there is none)."""
    ok = [not f for f in _failed(comp)]
    planned = comp[comp["algorithm"].str.startswith("planned").to_numpy() & ok]
    if planned.empty:
        return ""
    parts = [f"{label(r['algorithm'])} N={r['n']}: {r['ours_layout_s']:.2f} s"
             for _, r in planned.iterrows()]
    return ("One-off layout solve per planned cell (wall time; not in Time): "
            + "; ".join(parts) + ".")

"""One function per results page: the stored run's folder in, the page's Markdown out.

Every number on a page is read from the stored files; the tables are stamped afterwards
(:func:`analysis.report.markdown.stamp_tables`)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from analysis.report.markdown import DASH, table

__all__ = ["table1", "compare", "safety", "sensitivity", "faults", "bench", "setup",
           "planned_over_bound", "read_csv"]


def _value(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"True": True, "False": False, "": None}.get(text, text)


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as f:
        return [{k: _value(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _json(path: Path) -> dict:
    return json.loads(Path(path).read_text(encoding="utf-8"))


def _figure(prefix: str, name: str, alt: str) -> str:
    return f"![{alt}]({prefix}{name})"


def table1(folder: Path, prefix: str) -> str:
    text = (folder / "table1.md").read_text(encoding="utf-8").splitlines()
    body = "\n".join(line for line in text if not line.startswith("# "))
    return ("# The paper's Table 1\n\n" + body.strip() + "\n\n"
            + _figure(prefix, "figure10.png", "Figure 10, ours") + "\n\n"
            + _figure(prefix, "figure9.png", "Figure 9, ours") + "\n")


def planned_over_bound(folder: Path) -> tuple[float, float, int]:
    """Mean and largest time to the full barrier over the makespan bound of the planned rows
    of a stored compare run, and how many rows."""
    ratios = [r["time_over_bound"] for r in read_csv(folder / "execution.csv")
              if str(r["plan"]).startswith("planned") and isinstance(r["time_over_bound"], float)]
    return sum(ratios) / len(ratios), max(ratios), len(ratios)


def compare(folder: Path, prefix: str) -> str:
    mean, worst, rows = planned_over_bound(folder)
    lay = table(read_csv(folder / "layouts.csv"), [
        ("n", "N", ""), ("method", "layout", ""), ("coverage_pct", "coverage (%)", ".2f"),
        ("capture_prob", "capture", ".3f"), ("enclosing_radius_m", "enclosing radius (m)", ".4f"),
        ("enclosing_radius_min_m", "radius bound (m)", ".4f"),
        ("radius_over_bound", "radius / bound", ".4f"),
        ("enclosing_radius_min_floor_m", "bound above the floor (m)", ".4f"),
        ("radius_over_floor_bound", "radius / floor bound", ".4f"), ("status", "status", "")])
    ex = table(read_csv(folder / "execution.csv"), [
        ("n", "N", ""), ("plan", "executor", ""), ("trials", "trials", ""),
        ("time_to_full_barrier_s", "full barrier (s)", ".2f"),
        ("makespan_bound_s", "makespan bound (s)", ".2f"),
        ("time_over_bound", "time / bound", ".3f"),
        ("coverage_at_arrival_pct", "cov. at arrival (%)", ".2f"),
        ("collisions", "collisions", ".0f")])
    cap = table(read_csv(folder / "capture.csv"), [
        ("n", "N", ""), ("sigma_m", "sigma (m)", ".1f"), ("capture_bound", "bound", ".4f"),
        ("capture_bound_floor", "bound above the floor", ".4f"),
        ("hex_capture", "hex", ".4f"), ("compact_capture", "compact", ".4f"),
        ("capture_capture", "capture NLP", ".4f"),
        ("capture_gain_vs_compact", "gain vs compact", ".4f")])
    return (f"# Heuristic vs optimal\n\nPlanned flight reached the full barrier in "
            f"{mean:.3f}× the rest-to-rest makespan bound on average, at most {worst:.3f}× "
            f"({rows} planned rows).\n\n## Layouts against their bounds\n\n{lay}\n\n"
            + _figure(prefix, "coverage_vs_n.png", "coverage against N") + "\n\n"
            + _figure(prefix, "layout_gallery.png", "layouts") + "\n\n"
            f"## Flights against the makespan bound\n\n{ex}\n\n"
            + _figure(prefix, "makespan_vs_bound.png", "time to full barrier against the bound")
            + f"\n\n## Capture probability against sigma\n\n{cap}\n\n"
            + _figure(prefix, "capture_vs_sigma.png", "capture against sigma") + "\n")


def safety(folder: Path, prefix: str) -> str:
    rows = read_csv(folder / "safety.csv")
    totals = {k: sum(r[k] for r in rows) for k in ("collisions", "violations", "ground_contacts")}
    closest = min(r["min_pair_m"] for r in rows)
    body = table(rows, [
        ("box", "start box", ""), ("algorithm", "executor", ""), ("n", "N", ""),
        ("trials", "trials", ""), ("collisions", "collisions", ""),
        ("violations", "violations", ""), ("ground_contacts", "ground contacts", ""),
        ("min_pair_m", "closest approach (m)", ".3f"), ("max_speed_mps", "max speed (m/s)", ".2f"),
        ("max_accel_mps2", "max accel. (m/s²)", ".2f"),
        ("filter_brakes_per_trial", "filter brakes per trial", ".1f")])
    return (f"# Safety study\n\nOver {sum(r['trials'] for r in rows)} trials in "
            f"{len(rows)} cells: {totals['collisions']} collisions, {totals['violations']} "
            f"violations, {totals['ground_contacts']} ground contacts; closest approach "
            f"{closest:.3f} m (continuous time).\n\n{body}\n\n"
            + _figure(prefix, "safety.png", "closest approach per cell") + "\n")


def _top(rows: list[dict], k: int = 3) -> list[dict]:
    cells: dict[tuple, list] = {}
    for r in rows:
        if r["index"] == "ST" and isinstance(r["value"], float) and not math.isnan(r["value"]):
            cells.setdefault((r["law"], r["output"]), []).append(r)
    out = []
    for (law, output), found in cells.items():
        best = sorted(found, key=lambda r: -r["value"])[:k]
        row = {"law": law, "output": output}
        for i, r in enumerate(best):
            wide = " (unresolved)" if r["conf"] > r["value"] else ""
            row[i] = f"`{r['parameter']}` {r['value']:.2f} ± {r['conf']:.2f}{wide}"
        out.append(row)
    return out


def sensitivity(folder: Path, prefix: str) -> str:
    cfg = _json(folder / "indices.json").get("config", {})
    body = table(_top(read_csv(folder / "indices.csv")), [
        ("law", "executor", ""), ("output", "output", ""), (0, "first", ""),
        (1, "second", ""), (2, "third", "")])
    head = (f"# Global sensitivity\n\nThe three largest total Sobol indices (ST ± 95 % "
            f"interval) per output, {cfg.get('samples', DASH)} base samples, N = "
            f"{cfg.get('n', DASH)}, {cfg.get('trials_per_sample', DASH)} trials per sample.\n\n")
    return head + body + "\n\n" + _figure(prefix, "sensitivity.png", "Sobol indices") + "\n"


def faults(folder: Path, prefix: str) -> str:
    body = table(read_csv(folder / "faults.csv"), [
        ("lost", "lost", ""), ("loss_time_s", "loss at (s)", ".0f"),
        ("coverage_at_arrival_pct", "cov. at arrival (%)", ".2f"),
        ("coverage_bound_pct", "bound (%)", ".2f"), ("capture_at_arrival", "capture", ".3f"),
        ("capture_bound", "capture bound", ".3f"), ("reformed_s", "re-formed (s)", ".1f"),
        ("moved", "UAVs moved", ".1f"), ("collisions", "collisions", ""),
        ("violations", "violations", "")])
    return ("# UAV loss and re-planning\n\n" + body + "\n\n"
            + _figure(prefix, "faults.png", "barrier at arrival after a loss") + "\n")


def _path(row: dict) -> str:
    return f"{'numba' if row.get('kernel') == 'numba' else 'numpy'} {row.get('pairs', '')}"


def bench(folder: Path, prefix: str) -> str:
    doc = _json(folder / "bench.json")
    rows = [dict(r, path=_path(r), us=1e6 * r["s_per_uav_step"],
                 usn=1e6 * r["s_per_uav_step_per_neighbour"],
                 trial=f"{r['s_per_trial_full']:.4g}{'*' if r.get('extrapolated') else ''}")
            for r in doc["rows"] if "skipped" not in r]
    body = table(rows, [
        ("batch", "batch", ""), ("n", "N", ""), ("engagement", "engagement", ""),
        ("path", "path", ""), ("trial", "s per trial", ""), ("us", "µs per UAV-step", ".3f"),
        ("neighbours", "neighbours", ".1f"), ("usn", "µs per UAV-step per neighbour", ".3f"),
        ("gain_vs_batch1", "gain vs batch 1", ".2f"), ("filter_cost", "filter cost", ".2f")])
    loop = doc.get("loop") or {}
    load = ", ".join(f"{x:.1f}" for x in doc.get("load_average") or [])
    text = ("# Speed\n\nBest of " + str(doc.get("repeat", DASH)) + " runs per case; the "
            "machine's load average (1, 5, 15 min) when the run started: " + (load or DASH)
            + ".\n\n" + body + "\n\n`*`: simulated for fewer steps and extrapolated.\n")
    if loop:
        text += (f"\nAgainst the plain-Python loop of the same step (`analysis/loop_reference.py`"
                 f"), measured in the same run: {loop['ratio']:.0f}× per trial at batch "
                 f"{loop['against']['batch']}, N = {loop['against']['n']} (the numpy path: "
                 f"{loop['ratio_numpy']:.0f}×).\n")
    return text


def setup(folder: Path, prefix: str) -> str:
    doc = _json(folder / "setup.json")
    body = table(doc["commands"], [("command", "command", lambda c: f"`{c}`"),
                                   ("wall_s", "wall time (s)", ".1f")])
    load = ", ".join(f"{x:.1f}" for x in doc.get("load_average") or [])
    return ("# Start-up and set-up\n\nWall time of whole commands, each in a fresh process "
            "(the machine's load average (1, 5, 15 min) when the run started: "
            + (load or DASH) + ").\n\n" + body + "\n\nWhat `" + doc["main_job"]["command"] + "` printed:\n\n```text\n"
            + doc["main_job"]["output"].rstrip() + "\n```\n")

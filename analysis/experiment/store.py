"""Results store of the experiment runner: one Parquet part per finished chunk, named by
everything its numbers depend on, and the layout cache of the planned algorithms.

A part is named ``<algorithm>_n<N>_t<start>-<stop>_<digest>.parquet``; the digest covers the
format version, the algorithm, the seed, the scenario, the motion law's parameters and, for a
planned algorithm, the layout search's budget. A rerun with the same configuration loads the
parts it finds, and a part whose contents are not the expected trials is recomputed.
"""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd

from baselines.registry import Algorithm, make_law
from planner.io import atomic_write
from planner.model.scenario import Scenario

__all__ = ["FORMAT_VERSION", "digest", "part_path", "load_part", "write_parquet",
           "load_layout", "save_layout"]

log = logging.getLogger(__name__)

FORMAT_VERSION = 3  # bump when the row schema or the trial streams change


def _layout_config(algorithm: Algorithm) -> str:
    """What a planned algorithm's layout depends on beyond scenario and seed."""
    if algorithm is Algorithm.PLANNED_COMPACT:
        from planner.layouts.search import SEARCH_VERSION, SearchBudget

        return f"{SEARCH_VERSION}:{SearchBudget()!r}"
    return ""


def digest(algorithm: Algorithm, scenario: Scenario, seed: int) -> str:
    """Digest of everything a chunk's numbers depend on, for part and cache names."""
    from planner.executor.engine import EXECUTOR_VERSION

    doc = {"version": FORMAT_VERSION, "executor": EXECUTOR_VERSION,
           "algorithm": algorithm.value, "seed": int(seed),
           "scenario": scenario.fields_dict(), "law": repr(make_law(algorithm)),
           "layout": _layout_config(algorithm)}
    text = json.dumps(doc, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def part_path(parts: Path, algorithm: Algorithm, n: int, start: int, stop: int,
              key: str) -> Path:
    return parts / f"{algorithm.value}_n{n}_t{start}-{stop}_{key}.parquet"


def load_part(path: Path, algorithm: Algorithm, n: int, start: int,
              stop: int) -> pd.DataFrame | None:
    """A stored part if it is readable and holds exactly the expected trials, else None."""
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001 — any unreadable part is recomputed
        log.warning("recomputing unreadable part %s (%s)", path, exc)
        return None
    ok = (len(df) == stop - start and set(df["algorithm"]) == {algorithm.value}
          and set(df["n"]) == {n} and list(df["trial"]) == list(range(start, stop)))
    if not ok:
        log.warning("recomputing part %s: unexpected contents", path)
        return None
    return df


def write_parquet(df: pd.DataFrame, path: Path) -> Path:
    return atomic_write(path, lambda p: df.to_parquet(p, index=False), suffix=".parquet")


def _layout_path(folder: Path, algorithm: Algorithm, n: int, key: str) -> Path:
    return Path(folder) / f"layout_{algorithm.value}_n{n}_{key}.npz"


def load_layout(folder: Path, algorithm: Algorithm, n: int,
                key: str) -> tuple[np.ndarray, float] | None:
    """A cached layout ``(slots (n, 3) m, solve_s)`` if present and sound, else None."""
    path = _layout_path(folder, algorithm, n, key)
    if not path.exists():
        return None
    try:
        with np.load(path) as z:
            slots, solve_s = np.array(z["slots"], dtype=float), float(z["solve_s"])
    except (OSError, ValueError, KeyError):
        slots = None
    if slots is None or slots.shape != (n, 3) or not np.all(np.isfinite(slots)):
        log.warning("ignoring unreadable layout cache %s", path)
        return None
    return slots, solve_s


def save_layout(folder: Path, algorithm: Algorithm, n: int, key: str, slots: np.ndarray,
                solve_s: float) -> Path:
    return atomic_write(_layout_path(folder, algorithm, n, key),
                        lambda p: np.savez(p, slots=slots, solve_s=solve_s), suffix=".npz")

"""Running a study: sample, evaluate the chunks (resumably, through the experiment store),
analyse, and write the outputs.

Chunks are whole Saltelli blocks or Morris trajectories. With an output folder each is stored
as it finishes, as ``DIR/parts/rows_<start>-<stop>_<key>.parquet``: a frame file of
:mod:`analysis.experiment.store` (header with the part format, the study's key
:meth:`StudyConfig.digest <analysis.sensitivity.design.StudyConfig.digest>` and the row
range; checksum of the decoded columns). A rerun loads the sound parts and computes only the
missing ones; a bad, truncated or foreign part is recomputed with a warning naming it.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from analysis.sensitivity.design import StudyConfig, design, horizon_of, validate_design
from analysis.sensitivity.figure import plot_indices
from analysis.sensitivity.indices import analyze, top_parameters
from analysis.sensitivity.params import LAWS, NEVER_COLUMN, OUTPUTS
from analysis.sensitivity.runs import ChunkTask, evaluate_task, output_columns

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["SMOKE_NOTE", "Study", "part_path", "part_columns", "load_rows", "store_rows",
           "run_study", "write_outputs"]

log = logging.getLogger(__name__)

#: What a smoke test (``StudyConfig.smoke``, ``--quick``) says wherever it shows indices.
SMOKE_NOTE = ("SMOKE TEST (--quick): far too few samples for these indices to mean "
              "anything; it only checks that the pipeline runs")


# --------------------------------------------------------------------------- the parts
def part_path(parts: Path, start: int, stop: int, key: str) -> Path:
    return Path(parts) / f"rows_{start:07d}-{stop:07d}_{key}.parquet"


def part_columns(names) -> dict[str, str]:
    """The schema of a stored chunk: ``sample``, the inputs, the outputs."""
    return {"sample": "int64", **{n: "float64" for n in names},
            **{c: "float64" for c in output_columns()}}


def _header(start: int, stop: int, key: str) -> dict:
    from analysis.experiment.store import FORMAT_VERSION

    return {"format_version": FORMAT_VERSION, "digest": key, "study": "sensitivity",
            "start": int(start), "stop": int(stop)}


def store_rows(df: "pd.DataFrame", path: Path, start: int, stop: int, key: str) -> Path:
    """Store a chunk's frame with its header, atomically."""
    from analysis.experiment.store import write_frame

    return write_frame(df, path, _header(start, stop, key))


def load_rows(path: Path, start: int, stop: int, key: str, X: np.ndarray,
              names) -> "pd.DataFrame | None":
    """A stored chunk if it is sound and holds this chunk's samples ``X``, else None (a
    warning names the file and the reason when a file is there but unusable)."""
    from analysis.experiment.store import BadPart, read_frame

    try:
        df = read_frame(path, _header(start, stop, key), columns=part_columns(names))
        if not np.array_equal(df["sample"].to_numpy(), np.arange(start, stop)) \
                or not np.array_equal(df[list(names)].to_numpy(float), X):
            raise BadPart("rows are not this chunk's samples")
        if not np.isfinite(df[output_columns()].to_numpy(float)).all():
            raise BadPart("non-finite outputs")
    except FileNotFoundError:
        return None
    except BadPart as exc:
        log.warning("recomputing part %s: %s", path, exc)
        return None
    return df


# --------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class Study:
    """A finished study: its config, the samples (inputs and outputs per row), the tidy
    indices, and how many chunks were loaded and computed."""

    config: StudyConfig
    samples: "pd.DataFrame"
    indices: "pd.DataFrame"
    horizon_s: float
    chunks_loaded: int
    chunks_computed: int
    wall_s: float

    def top(self, k: int = 3) -> "pd.DataFrame":
        return top_parameters(self.indices, k)

    def title(self) -> str:
        """The figure's title (a smoke test's first line says it is one)."""
        c = self.config
        text = (f"{c.method}, N = {c.samples} ({c.evaluations} evaluations), n = {c.n} UAVs, "
                f"{c.trials} trials per sample, H = {self.horizon_s:.1f} s")
        return f"{SMOKE_NOTE}\n{text}" if c.smoke else text

    def figure(self, path=None):
        return plot_indices(self.indices, path, title=self.title())

    def to_dict(self) -> dict:
        top = self.top()
        head = {"smoke_test": self.config.smoke}
        if self.config.smoke:
            head["note"] = SMOKE_NOTE
        return {**head, "config": self.config.to_dict(), "horizon_s": self.horizon_s,
                "laws": list(LAWS), "outputs": list(OUTPUTS),
                "never_full": {law: float(self.samples[f"{law}.{NEVER_COLUMN}"].mean())
                               for law in LAWS},
                "indices": self.indices.to_dict(orient="records"),
                "top3": top.to_dict(orient="records"),
                "chunks_loaded": self.chunks_loaded, "chunks_computed": self.chunks_computed,
                "wall_s": self.wall_s}


def _scheduler(value):
    """``value`` checked: None, a scheduler object, or a valid address string."""
    if isinstance(value, str):
        from analysis.experiment.scheduler import parse_scheduler

        return parse_scheduler(value, name="scheduler")
    return value


def run_study(cfg: StudyConfig, out_dir=None, *, scheduler=None, workers: int | None = None,
              progress: bool = True, figure: bool = True) -> Study:
    """Sample, evaluate (resumably with ``out_dir``), analyse.

    ``scheduler``: ``None`` (this process; a process pool with ``workers`` > 1),
    ``"local"`` (a Dask LocalCluster of ``workers`` processes, default the CPUs),
    ``"tcp://HOST:PORT"`` (an existing Dask cluster) or a
    :class:`analysis.experiment.scheduler.Scheduler`; the results do not depend on it.
    With ``out_dir`` every chunk is stored under ``out_dir/parts/`` as it finishes and a
    rerun computes only the missing ones; ``samples.parquet``, ``indices.csv``,
    ``indices.json`` and (with ``figure``) ``sensitivity.png`` are written at the end. Ctrl-C
    raises ``KeyboardInterrupt`` naming the chunks stored.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    from analysis.experiment.runner import map_chunks

    scheduler = _scheduler(scheduler)
    t0 = time.perf_counter()
    X = design(cfg)
    validate_design(cfg, X)
    horizon = horizon_of(cfg, X)
    out = Path(out_dir) if out_dir is not None else None
    parts = out / "parts" if out is not None else None
    key = cfg.digest()
    step = cfg.block * cfg.chunk
    spans = [(a, min(a + step, len(X))) for a in range(0, len(X), step)]
    done: dict[int, pd.DataFrame] = {}
    if parts is not None:
        for a, b in spans:
            df = load_rows(part_path(parts, a, b, key), a, b, key, X[a:b], cfg.names)
            if df is not None:
                done[a] = df
    loaded = stored = len(done)
    tasks = [ChunkTask(a, b, X[a:b], cfg, horizon) for a, b in spans if a not in done]
    bar = tqdm(total=len(X), initial=sum(len(d) for d in done.values()), unit="sample",
               desc="sensitivity", disable=not progress)

    def finish(i: int, df) -> None:
        nonlocal stored
        t = tasks[i]
        if parts is not None:
            store_rows(df, part_path(parts, t.start, t.stop, key), t.start, t.stop, key)
            stored += 1
        done[t.start] = df
        bar.update(t.stop - t.start)

    try:  # no scheduler and no workers: in this process
        if tasks:
            map_chunks(evaluate_task, tasks, scheduler=scheduler, on_result=finish,
                       workers=1 if scheduler is None and workers is None else workers)
    except KeyboardInterrupt:
        raise KeyboardInterrupt(f"interrupted: {stored} of {len(spans)} chunks stored"
                                + ("; rerun the same command to resume" if parts else "")
                                ) from None
    finally:
        bar.close()
    samples = pd.concat([done[a] for a, _ in spans], ignore_index=True)
    study = Study(cfg, samples, analyze(cfg, samples), horizon, loaded, len(tasks),
                  time.perf_counter() - t0)
    if out is not None:
        write_outputs(study, out, figure=figure)
    return study


def write_outputs(study: Study, out: Path, *, figure: bool = True) -> list[Path]:
    """``samples.parquet``, ``indices.csv``, ``indices.json`` and (with ``figure``)
    ``sensitivity.png`` of ``study`` in ``out``, each written atomically."""
    from analysis.experiment.store import write_parquet
    from planner.io import atomic_write, write_json

    files = [write_parquet(study.samples, out / "samples.parquet"),
             atomic_write(out / "indices.csv",
                          lambda p: study.indices.to_csv(p, index=False), suffix=".csv"),
             write_json(out / "indices.json", study.to_dict())]
    if figure:
        import matplotlib.pyplot as plt

        plt.close(study.figure(out / "sensitivity.png"))
        files.append(out / "sensitivity.png")
    return files

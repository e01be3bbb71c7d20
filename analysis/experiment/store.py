"""Results store of the experiment runner: one Parquet part per finished chunk, named by
everything its numbers depend on, the layout cache of the planned algorithms, and the
per-chunk locks that let several runners share one ``--out``.

Names
-----
A part is named ``<algorithm>_n<N>_t<start>-<stop>_<digest>.parquet``; the digest covers the
file format version, the source of the code that computes a chunk
(:func:`planner.provenance.source_digest` of :data:`STORE_SOURCES`: the simulation, the
metrics and this package), the algorithm, the seed, the scenario, the motion law's
parameters and, for a planned algorithm, the layout search's budget. No hand-raised version
number enters it, so an edit to that code cannot leave a stale part behind. A layout cache
is ``layout_<algorithm>_n<N>_<digest>.npz``.

A part cannot be poisoned
-------------------------
A part is a frame file of :mod:`analysis.experiment.frames` (the container every stored
frame of the project uses): its Parquet key-value metadata holds a JSON header with
``format_version``, the config ``digest``, ``algorithm``, ``n``, ``start``, ``stop``,
``seed``, the ``schema`` (column names and dtypes, in order) and ``sha256``, a checksum of the
data. :func:`load_part` trusts a part only if

- the file reads (a truncated file has no Parquet footer and fails here),
- the header exists and names this format version, this digest and this chunk (a foreign
  part copied in from another configuration fails here; so does a part rewritten by a tool
  that dropped the metadata, e.g. ``pd.read_parquet`` then ``to_parquet``),
- the columns and dtypes are exactly :func:`expected_columns` (a missing, extra or retyped
  column fails),
- the checksum of the decoded columns matches the header (an edited value fails even when
  the editor kept the metadata),
- every value is in range (:func:`check_rows`): coverage in [0, 100] %, counts integral and
  >= 0 (deployed UAVs at most ``n``), times, areas and distances >= 0, no infinities, and the
  ``algorithm``, ``n``, ``trial`` and ``seed`` columns are those of the chunk.

Anything else is reported with one warning naming the file and the reason, and the chunk is
recomputed and rewritten. The same checks run before a part is written, so the store never
holds a part its reader would reject.

The layout cache (``.npz``) holds the slots, the solve time and the same kind of header
(digest, algorithm, ``n``, checksum); a cache that does not load or does not match — a
truncated zip raises ``BadZipFile`` — is recomputed with a warning, never raised.

Locks
-----
:func:`lock_chunk` takes an exclusive POSIX record lock (``fcntl.lockf``) on
``<part>.lock`` beside the part. The kernel releases such a lock when its process ends, however
it ends (``SIGKILL`` included), so a lock is never stale: a lock file left behind by a killed
runner is simply taken by the next one. Record locks belong to the process, so worker
processes forked later do not hold them. The holder removes the lock file when done, while
still holding it; a taker checks that the file it locked is still the one at the path
(inode), which closes the race with that removal.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.experiment.frames import (META_KEY, BadPart, check_schema, data_sha256,
                                        read_frame, write_frame)
from baselines.registry import Algorithm, make_law
from planner import provenance
from planner.io import atomic_write
from planner.model.scenario import Scenario

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no locking between runners
    fcntl = None

__all__ = ["FORMAT_VERSION", "META_KEY", "STORE_SOURCES", "BadPart", "digest", "part_path",
           "part_header", "expected_columns", "data_sha256", "check_rows", "load_part",
           "write_part", "write_frame", "read_frame", "write_parquet", "load_layout",
           "save_layout", "ChunkLock", "lock_chunk", "remove_leftovers"]

log = logging.getLogger(__name__)

#: The file format of parts and layout caches (their header fields and key columns): bump
#: when it changes. What the numbers are computed by is in the digest (STORE_SOURCES).
FORMAT_VERSION = 4
#: The modules whose source a chunk's numbers depend on: the simulation and the metrics,
#: and this package (how a chunk is simulated, its timing columns, its checks).
STORE_SOURCES = (*provenance.RESULT_SOURCES, "analysis.experiment")

_KEY_DTYPES = {"algorithm": "string", "n": "int64", "trial": "int64", "seed": "string"}
_EXTRA_COLUMNS = ("layout_s", "assign_s")
#: counts that cannot exceed the swarm size
_PER_UAV_COUNTS = ("deployed", "holding", "deployed_at_arrival")
#: other counts (events, onsets)
_COUNTS = ("violations", "collisions", "ground_contacts", "filter_brakes", "start_conflicts")
#: per-trial values that are always defined
_ALWAYS_DEFINED = ("voronoi_reference_m2", "wall_s", "cpu_s", "layout_s", "assign_s")
#: finite but of either sign
_SIGNED = ("min_altitude_m",)


def _layout_config(algorithm: Algorithm) -> str:
    """What a planned algorithm's layout depends on beyond scenario, seed and source."""
    if algorithm is Algorithm.PLANNED_COMPACT:
        from planner.layouts.search import SearchBudget

        return repr(SearchBudget())
    return ""


def digest(algorithm: Algorithm, scenario: Scenario, seed: int) -> str:
    """Digest of everything a chunk's numbers depend on, for part and cache names: the
    file format, the source of :data:`STORE_SOURCES`, the algorithm and its law, the seed,
    the scenario and (compact layouts) the search budget."""
    doc = {"format": FORMAT_VERSION, "source": provenance.source_digest(*STORE_SOURCES),
           "algorithm": algorithm.value, "seed": int(seed),
           "scenario": scenario.fields_dict(), "law": repr(make_law(algorithm)),
           "layout": _layout_config(algorithm)}
    text = json.dumps(doc, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def part_path(parts: Path, algorithm: Algorithm, n: int, start: int, stop: int,
              key: str) -> Path:
    return parts / f"{algorithm.value}_n{n}_t{start}-{stop}_{key}.parquet"


def part_header(algorithm: Algorithm, n: int, start: int, stop: int, seed: int,
                key: str) -> dict:
    """The identity fields of a part's header (:func:`write_frame` adds schema and
    checksum)."""
    return {"format_version": FORMAT_VERSION, "digest": key, "algorithm": algorithm.value,
            "n": int(n), "start": int(start), "stop": int(stop), "seed": int(seed)}


# ----------------------------------------------------------------------------- schema
def expected_columns() -> dict[str, str]:
    """The row schema of a part, in column order: ``{name: kind}`` with kind ``"string"``,
    ``"int64"`` or ``"float64"`` (the key columns, every RunMetrics field, layout_s,
    assign_s)."""
    from analysis.metrics import RunMetrics

    cols = dict(_KEY_DTYPES)
    cols.update({f.name: "float64" for f in fields(RunMetrics)})
    cols.update({c: "float64" for c in _EXTRA_COLUMNS})
    return cols


def _check_keys(df: pd.DataFrame, algorithm: Algorithm, n: int, start: int, stop: int,
                seed: int) -> None:
    trials = np.arange(start, stop)
    if len(df) != len(trials):
        raise BadPart(f"{len(df)} rows, expected {len(trials)} (trials {start}..{stop - 1})")
    if not (df["trial"].to_numpy() == trials).all():
        raise BadPart(f"trial indices are not {start}..{stop - 1}")
    if not (df["algorithm"] == algorithm.value).all():
        raise BadPart(f"algorithm column is not {algorithm.value!r}")
    if not (df["n"].to_numpy() == n).all():
        raise BadPart(f"n column is not {n}")
    if list(df["seed"]) != [f"{seed}:{n}:{k}" for k in trials]:
        raise BadPart(f"seed column is not the streams {seed}:{n}:k")


def _range_problem(name: str, v: np.ndarray, n: int) -> str | None:
    nan = np.isnan(v)
    if np.isinf(v).any():
        return f"{name} holds an infinite value"
    if name in _ALWAYS_DEFINED or name in _COUNTS or name in _PER_UAV_COUNTS:
        if nan.any():
            return f"{name} holds NaN"
    x = v[~nan]
    if name in _SIGNED:
        return None
    if (x < 0).any():
        return f"{name} = {float(x[x < 0][0])!r} < 0"
    if name.endswith("_pct") and (x > 100).any():
        return f"{name} = {float(x[x > 100][0])!r} outside [0, 100] %"
    if (name in _COUNTS or name in _PER_UAV_COUNTS) and (x != np.round(x)).any():
        return f"{name} is not a whole count"
    if name in _PER_UAV_COUNTS and (x > n).any():
        return f"{name} = {float(x[x > n][0])!r} exceeds n = {n}"
    if name == "safety_filter" and not np.isin(x, (0.0, 1.0)).all():
        return f"{name} is not 0 or 1"
    return None


def check_rows(df: pd.DataFrame, algorithm: Algorithm, n: int, start: int, stop: int,
               seed: int) -> None:
    """Raise :class:`BadPart` unless ``df`` is exactly the rows of trials ``start .. stop-1``
    of ``(algorithm, n)`` under ``seed``, with the schema of :func:`expected_columns` and every
    value in range."""
    columns = expected_columns()
    check_schema(df, columns)
    _check_keys(df, algorithm, n, start, stop, seed)
    for name, kind in columns.items():
        if kind == "float64":
            bad = _range_problem(name, df[name].to_numpy(dtype=float), n)
            if bad:
                raise BadPart(bad)


def load_part(path: Path, algorithm: Algorithm, n: int, start: int, stop: int, seed: int,
              key: str) -> pd.DataFrame | None:
    """A stored part if it passes every check of this module, else None (with a warning
    naming the file and the reason; None without warning when there is no file)."""
    try:
        df = read_frame(path, part_header(algorithm, n, start, stop, seed, key),
                        columns=expected_columns())
        check_rows(df, algorithm, n, start, stop, seed)
    except FileNotFoundError:
        return None
    except BadPart as exc:
        log.warning("recomputing part %s: %s", path, exc)
        return None
    return df


def write_part(df: pd.DataFrame, path: Path, algorithm: Algorithm, n: int, start: int,
               stop: int, seed: int, key: str) -> Path:
    """Check ``df`` as :func:`load_part` would, then write it with its header, atomically.

    Raises
    ------
    BadPart
        ``df`` fails the checks (a bug in the computation, not in the store).
    """
    try:
        check_rows(df, algorithm, n, start, stop, seed)
    except BadPart as exc:
        raise BadPart(f"refusing to store chunk {path.name}: {exc}") from None
    return write_frame(df, path, part_header(algorithm, n, start, stop, seed, key))


def write_parquet(df: pd.DataFrame, path: Path) -> Path:
    """Write a frame (e.g. the final results) as Parquet, atomically."""
    return atomic_write(path, lambda p: df.to_parquet(p, index=False), suffix=".parquet")


# ------------------------------------------------------------------------ layout cache
def _layout_path(folder: Path, algorithm: Algorithm, n: int, key: str) -> Path:
    return Path(folder) / f"layout_{algorithm.value}_n{n}_{key}.npz"


def _layout_sha(slots: np.ndarray, solve_s: float) -> str:
    h = hashlib.sha256(np.ascontiguousarray(slots, dtype="<f8").tobytes())
    h.update(np.float64(solve_s).astype("<f8").tobytes())
    return h.hexdigest()


def _read_layout(path: Path, algorithm: Algorithm, n: int, key: str):
    try:
        with np.load(path, allow_pickle=False) as z:
            slots = np.array(z["slots"], dtype=float)
            solve_s = float(z["solve_s"])
            head = json.loads(str(z["meta"]))
    except KeyError as exc:
        raise BadPart(f"no {exc} entry (written by an older version?)") from None
    except Exception as exc:  # noqa: BLE001 — BadZipFile, EOFError, zlib.error, ValueError…
        raise BadPart(f"unreadable ({type(exc).__name__}: {exc})") from None
    want = {"format_version": FORMAT_VERSION, "digest": key, "algorithm": algorithm.value,
            "n": int(n)}
    for field, value in want.items():
        if not isinstance(head, dict) or head.get(field) != value:
            raise BadPart(f"header {field} is not {value!r} (a cache of another "
                          "configuration)")
    if slots.shape != (n, 3):
        raise BadPart(f"slots have shape {slots.shape}, expected ({n}, 3)")
    if not np.all(np.isfinite(slots)) or not (np.isfinite(solve_s) and solve_s >= 0):
        raise BadPart("non-finite slots or solve time")
    if head.get("sha256") != _layout_sha(slots, solve_s):
        raise BadPart("checksum mismatch")
    return slots, solve_s


def load_layout(folder: Path, algorithm: Algorithm, n: int,
                key: str) -> tuple[np.ndarray, float] | None:
    """A cached layout ``(slots (n, 3) m, solve_s)`` if present and sound, else None (with a
    warning naming the file and the reason when a file is there but unusable)."""
    path = _layout_path(folder, algorithm, n, key)
    if not path.exists():
        return None
    try:
        return _read_layout(path, algorithm, n, key)
    except BadPart as exc:
        log.warning("recomputing layout cache %s: %s", path, exc)
        return None


def save_layout(folder: Path, algorithm: Algorithm, n: int, key: str, slots: np.ndarray,
                solve_s: float) -> Path:
    slots = np.asarray(slots, dtype=float)
    head = json.dumps({"format_version": FORMAT_VERSION, "digest": key,
                       "algorithm": algorithm.value, "n": int(n),
                       "sha256": _layout_sha(slots, solve_s)}, sort_keys=True)
    return atomic_write(_layout_path(folder, algorithm, n, key),
                        lambda p: np.savez(p, slots=slots, solve_s=solve_s,
                                           meta=np.array(head)), suffix=".npz")


# ------------------------------------------------------------------------------ locks
@dataclass
class ChunkLock:
    """An exclusive lock on one chunk, held by this process until :meth:`release`."""

    path: Path
    fd: int | None

    def release(self) -> None:
        """Remove the lock file (still holding it) and drop the lock; idempotent."""
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass
        finally:
            os.close(self.fd)
            self.fd = None


def lock_chunk(part: Path, *, wait: bool = False) -> ChunkLock | None:
    """Lock the chunk of ``part`` for this process: a :class:`ChunkLock`, or None when another
    live process holds it (``wait=False``). With ``wait=True``, block until it is free (the
    holder finished or died)."""
    path = Path(str(part) + ".lock")
    path.parent.mkdir(parents=True, exist_ok=True)
    if fcntl is None:  # pragma: no cover
        return ChunkLock(path, None)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except (BlockingIOError, PermissionError):
            os.close(fd)
            return None
        except BaseException:
            os.close(fd)
            raise
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the holder removed the file after we opened it: lock the new one
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        return ChunkLock(path, fd)


def remove_leftovers(part: Path) -> None:
    """Remove temporary files of ``part`` left by a writer that was killed mid-write (call
    only while holding the chunk's lock: nobody else writes that part)."""
    for tmp in Path(part).parent.glob(f".{Path(part).name}.*"):
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass

"""What a stored result was computed by: a digest of the source code that determines it.

A store keyed on a hand-raised version number goes stale the day someone forgets to raise
it. Keys built from :func:`source_digest` cannot: any change to the source of the named
modules gives a new digest, and so a new key. (A change to a comment does too; that costs a
recomputation, never a stale result.)
"""

from __future__ import annotations

import hashlib
import importlib.util
from functools import lru_cache
from pathlib import Path

__all__ = ["RESULT_SOURCES", "source_digest", "source_files"]

#: the code every simulated result goes through: scenario, layouts, bounds, assignment,
#: executor, baselines and the per-trial metrics
RESULT_SOURCES = ("planner", "baselines", "analysis.metrics", "analysis.voronoi")


def source_files(*modules: str) -> dict[str, Path]:
    """The ``.py`` files of the named modules or packages (a package: all of its tree), keyed
    by their path below the folder that holds the top package (``planner/plans.py``)."""
    files: dict[str, Path] = {}
    for name in modules:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            raise ValueError(f"no module named {name!r}")
        package = spec.submodule_search_locations
        root = Path(spec.origin).parents[name.count(".") + bool(package)]
        found = ([p for folder in package for p in Path(folder).rglob("*.py")]
                 if package else [Path(spec.origin)])
        files.update({p.relative_to(root).as_posix(): p for p in found})
    return dict(sorted(files.items()))


@lru_cache(maxsize=None)
def source_digest(*modules: str) -> str:
    """SHA-256 (16 hex characters) of the source of ``modules`` (default
    :data:`RESULT_SOURCES`): each file's path below its top package, then its bytes. Two
    checkouts of the same code give the same digest wherever they live."""
    h = hashlib.sha256()
    for rel, path in source_files(*(modules or RESULT_SOURCES)).items():
        h.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]

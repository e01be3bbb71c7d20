"""A validated, checksummed Parquet file of one frame: the container of every stored part.

A frame file is an ordinary Parquet file whose key-value metadata (key :data:`META_KEY`)
holds a JSON header: the caller's identity fields (what the data are, e.g. a format version,
a config digest, a row range), plus ``schema`` (column names and kinds, in order) and
``sha256`` (:func:`data_sha256` of the decoded columns), both added by :func:`write_frame`.
:func:`read_frame` returns the frame only if

- the file reads (a truncated file has no Parquet footer and fails here),
- the header exists and each identity field is the one asked for (a foreign file, a file
  rewritten by a tool that dropped the metadata, or a file of another configuration fails),
- the columns and their kinds are exactly those asked for (when given) and those of the
  header,
- the checksum of the decoded columns matches the header (an edited value fails even when
  the editor kept the metadata).

Anything else raises :class:`BadPart` with the reason. Why the checksum is over the decoded
columns and lives in the file itself: a frame and its checksum are then one file, written by
one atomic ``os.replace`` (:func:`planner.io.atomic_write`), and the checksum does not depend
on the compression or the pyarrow version.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path

import numpy as np
import pandas as pd

from planner.io import atomic_write

__all__ = ["META_KEY", "BadPart", "column_kind", "schema_of", "data_sha256", "check_schema",
           "frame_header", "write_frame", "read_frame"]

META_KEY = b"swarmbarrier"  # Parquet key-value metadata key of a frame's header

#: how a mismatch of a conventional identity field reads; others: "header F is X, expected Y"
_MISMATCH = {
    "format_version": "format version {got!r}, expected {want!r}",
    "digest": "config digest {got!r}, expected {want!r} (a part of another configuration)",
}


class BadPart(ValueError):
    """A part or layout cache that must not be used; the message is the reason."""


def column_kind(series: pd.Series) -> str:
    """``"string"`` for a string column, else the dtype's name (``"int64"``, ``"float64"``…)."""
    if pd.api.types.is_string_dtype(series.dtype) and not pd.api.types.is_bool_dtype(
            series.dtype):
        return "string"
    return str(series.dtype)


def schema_of(df: pd.DataFrame) -> dict[str, str]:
    """``{column: kind}`` of ``df``, in column order (:func:`column_kind`)."""
    return {str(c): column_kind(df[c]) for c in df.columns}


def data_sha256(df: pd.DataFrame) -> str:
    """Checksum of a frame's decoded contents: every column's name, kind and values (raw
    little-endian bytes of numbers, UTF-8 of strings), in column order. Independent of how
    the Parquet file encodes or compresses them."""
    h = hashlib.sha256()
    for name in df.columns:
        s = df[name]
        kind = column_kind(s)
        h.update(json.dumps([str(name), kind, len(s)]).encode())
        if kind == "string":
            h.update(json.dumps([None if pd.isna(v) else str(v) for v in s]).encode())
        else:
            values = np.ascontiguousarray(s.to_numpy())
            h.update(values.astype(values.dtype.newbyteorder("<"), copy=False).tobytes())
    return h.hexdigest()


def check_schema(df: pd.DataFrame, want: dict[str, str]) -> None:
    """Raise :class:`BadPart` unless ``df`` has exactly the columns ``want`` (``{name:
    kind}``), in that order, of those kinds."""
    got = schema_of(df)
    missing = [c for c in want if c not in got]
    if missing:
        raise BadPart(f"missing column(s) {', '.join(missing)}")
    extra = [c for c in got if c not in want]
    if extra:
        raise BadPart(f"unexpected column(s) {', '.join(extra)}")
    if list(got) != list(want):
        raise BadPart("columns out of order")
    wrong = [f"{c} is {got[c]}, expected {want[c]}" for c in want if got[c] != want[c]]
    if wrong:
        raise BadPart("wrong dtype: " + "; ".join(wrong))


def frame_header(df: pd.DataFrame, header: dict) -> dict:
    """The header :func:`write_frame` stores: ``header`` plus ``schema`` and ``sha256`` of
    ``df``."""
    return {**header, "schema": [[c, k] for c, k in schema_of(df).items()],
            "sha256": data_sha256(df)}


def write_frame(df: pd.DataFrame, path: Path, header: dict) -> Path:
    """Write ``df`` (no index) to ``path`` as Parquet with its header
    (:func:`frame_header`; ``header`` must be JSON), atomically. Checks nothing about the
    values: a caller with rules checks them first."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    head = json.dumps(frame_header(df, header), sort_keys=True)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           META_KEY: head.encode()})
    return atomic_write(path, lambda p: pq.write_table(table, p), suffix=".parquet")


def _decode(data: bytes) -> tuple[dict, pd.DataFrame]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        meta = pq.read_metadata(pa.BufferReader(data)).metadata or {}
        df = pd.read_parquet(io.BytesIO(data))
    except Exception as exc:  # noqa: BLE001 — any unreadable file is a bad part
        raise BadPart(f"unreadable ({type(exc).__name__}: {exc})") from None
    if META_KEY not in meta:
        raise BadPart("no swarmbarrier header (foreign file, or rewritten by another tool)")
    try:
        head = json.loads(meta[META_KEY])
    except ValueError:
        raise BadPart("corrupt swarmbarrier header") from None
    if not isinstance(head, dict):
        raise BadPart("corrupt swarmbarrier header")
    return head, df


def read_frame(path: Path, header: dict, *,
               columns: dict[str, str] | None = None) -> pd.DataFrame:
    """The frame stored at ``path`` by :func:`write_frame`, if it is sound and is the one
    ``header`` names.

    Parameters
    ----------
    path : the file
    header : dict — identity fields the stored header must hold, each with this value
        (checked in this order)
    columns : ``{name: kind}``, optional — the exact schema the frame must have

    Raises
    ------
    FileNotFoundError
        there is no file.
    BadPart
        anything else is wrong; the message is the reason.
    """
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise BadPart(f"unreadable ({exc})") from None
    head, df = _decode(data)
    for field, want in header.items():
        got = head.get(field)
        if got != want:
            text = _MISMATCH.get(field, "header {field} is {got!r}, expected {want!r}")
            raise BadPart(text.format(field=field, got=got, want=want))
    if columns is not None:
        check_schema(df, columns)
        if head.get("schema") != [[c, k] for c, k in columns.items()]:
            raise BadPart("header schema is not the current row schema")
    elif head.get("schema") != [[c, k] for c, k in schema_of(df).items()]:
        raise BadPart("header schema does not match the data")
    if head.get("sha256") != data_sha256(df):
        raise BadPart("checksum mismatch (data changed after it was written)")
    return df

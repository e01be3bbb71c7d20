"""Markdown pieces of the generated pages: tables, stamps before tables, README blocks."""

from __future__ import annotations

import math
import re
from typing import Callable, Iterable, Sequence

__all__ = ["table", "stamp_tables", "tables_without_stamp", "fill_blocks", "blocks_of",
           "DASH"]

DASH = "—"  # an undefined value (no trial reached it, no paper value)


def _cell(value, fmt) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return DASH
    if callable(fmt):
        return fmt(value)
    return format(value, fmt) if fmt else str(value)


def table(rows: Iterable[dict], columns: Sequence[tuple[str, str, str | Callable]]) -> str:
    """A Markdown table: ``columns`` holds ``(key, heading, format)``; NaN prints as —."""
    lines = ["| " + " | ".join(h for _, h, _ in columns) + " |",
             "|" + "---|" * len(columns)]
    for row in rows:
        lines.append("| " + " | ".join(_cell(row.get(k), f) for k, _, f in columns) + " |")
    return "\n".join(lines)


def _is_row(line: str) -> bool:
    return line.lstrip().startswith("|")


def stamp_tables(markdown: str, stamp_line: str) -> str:
    """``markdown`` with ``stamp_line`` on its own line before every table."""
    out: list[str] = []
    lines = markdown.splitlines()
    for i, line in enumerate(lines):
        if _is_row(line) and (i == 0 or not _is_row(lines[i - 1])):
            if out and out[-1].strip():
                out.append("")
            out += [stamp_line, ""]
        out.append(line)
    return "\n".join(out) + ("\n" if markdown.endswith("\n") else "")


def tables_without_stamp(markdown: str, prefix: str) -> list[int]:
    """Line numbers (1-based) of tables whose nearest non-blank line above is not a stamp."""
    lines = markdown.splitlines()
    bad = []
    for i, line in enumerate(lines):
        if _is_row(line) and (i == 0 or not _is_row(lines[i - 1])):
            above = next((lines[j] for j in range(i - 1, -1, -1) if lines[j].strip()), "")
            if not above.startswith(prefix):
                bad.append(i + 1)
    return bad


_BLOCK = re.compile(r"(<!-- generated:(?P<name>[\w-]+) -->\n)(?P<body>.*?)"
                    r"(<!-- /generated:(?P=name) -->)", re.S)


def blocks_of(text: str) -> dict[str, str]:
    """The generated blocks of a document: name -> the text between its two markers."""
    return {m["name"]: m["body"] for m in _BLOCK.finditer(text)}


def fill_blocks(text: str, blocks: dict[str, str]) -> str:
    """``text`` with every marked block replaced by ``blocks[name]``; ``KeyError`` for a
    block the generator does not make."""
    def put(m: re.Match) -> str:
        body = blocks[m["name"]]
        return m.group(1) + body.rstrip("\n") + "\n" + m.group(4)
    return _BLOCK.sub(put, text)

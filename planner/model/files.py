"""Reading an input file (a scenario, a vehicle): TOML, or JSON by its ``.json`` suffix, as the
parsed document, with every failure a ``ValueError`` that names the file."""

from __future__ import annotations

from pathlib import Path

__all__ = ["read_document"]


def read_document(path, what: str) -> tuple[Path, object]:
    """``(path, document)`` of the TOML or JSON file ``path``; ``what`` names the file in the
    errors (``"scenario file"``): unreadable, not UTF-8, bad syntax."""
    import json
    import tomllib

    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read {what} {str(path)!r}: {exc.strerror}") from None
    try:
        if path.suffix == ".json":
            return path, json.loads(text)
        return path, tomllib.loads(text.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a valid {what} ({exc})") from None

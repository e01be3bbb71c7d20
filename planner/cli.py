"""The one command-line convention of every entry point.

- ``main(argv) -> int``: 0 on success, 2 on a usage error or bad input; tests call it.
- Every usage error is one line ``error: ...`` on stderr naming the option, and exit status 2
  (argparse's own usage block is not printed).
- Arguments are checked before any work starts; heavy modules (CasADi, cvxpy, pandas,
  matplotlib) load after parsing, so ``--help`` answers at once.
- ``--scenario FILE.toml`` replaces the paper's scenario (keys are the
  :class:`~planner.model.scenario.Scenario` field names).

This module imports only the standard library and :mod:`planner.model`.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Callable

__all__ = ["UsageError", "Parser", "HelpFormatter", "run_main", "positive_int", "nonnegative_int",
           "ranged_int", "positive_float", "nonnegative_float", "ranged_float", "add_scenario_option",
           "add_force_option",
           "add_vehicle_option", "vehicle_arg", "scenario_from", "with_margin", "output_path",
           "emit"]


class UsageError(Exception):
    """A bad command-line argument: reported as one ``error:`` line, exit status 2."""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` with each option's default said once: ``(default: X)`` is appended only
    when the option has a default worth stating (not ``None``, not an on/off flag's
    ``False``) and its help does not state the default itself (the word "default")."""

    def _get_help_string(self, action: argparse.Action) -> str:  # argparse hook
        text = action.help or ""
        if action.default is None or action.nargs == 0 or "default" in text.lower():
            return text
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors raise :class:`UsageError` instead of printing the
    usage block and exiting, and whose ``--help`` states each default once
    (:class:`HelpFormatter`)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # argparse hook
        raise UsageError(message)


def run_main(parser: argparse.ArgumentParser, body: Callable[[argparse.Namespace], int],
             argv: list[str] | None) -> int:
    """Parse ``argv`` and run ``body(args)`` under the convention of this module.

    ``ValueError`` (and its subclasses, e.g. an infeasible layout) raised by ``body`` is bad
    input: its message is printed as one ``error:`` line and 2 returned. A write failure or
    running out of memory is one line and 1; Ctrl-C is one line and 130.
    """
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help, --version
        return int(exc.code or 0)
    try:
        return int(body(args) or 0)
    except (UsageError, ValueError) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. a full disk (/dev/full-style) when the output is written
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    except MemoryError:
        print("error: out of memory (the run did not fit in this machine's memory; "
              "lower --n or --trials)", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:  # Ctrl-C: one line and status 130, not a traceback
        print(str(exc) if str(exc) else "interrupted: this run wrote nothing; rerun the same "
              "command (it resumes a study from what its --out folder already holds)",
              file=sys.stderr)
        return 130


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _int(text: str, minimum: int) -> int:
    try:
        value = int(text, 10)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _int(text, 1)


def nonnegative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _int(text, 0)


def ranged_int(low: int, high: int) -> Callable[[str], int]:
    """argparse type: an integer in ``[low, high]``."""
    def parse(text: str) -> int:
        value = _int(text, low)
        if value > high:
            raise argparse.ArgumentTypeError(f"must be <= {high}, got {value}")
        return value
    return parse


def positive_float(text: str) -> float:
    """argparse type: a finite real > 0."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be finite and > 0, got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """argparse type: a finite real >= 0."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be finite and >= 0, got {text!r}")
    return value


def ranged_float(low: float, high: float, *, low_open: bool = False) -> Callable[[str], float]:
    """argparse type: a finite real in ``[low, high]`` (``(low, high]`` with ``low_open``)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        above = value > low if low_open else value >= low
        if not (math.isfinite(value) and above and value <= high):
            raise argparse.ArgumentTypeError(
                f"must lie in {'(' if low_open else '['}{low:g}, {high:g}], got {text!r}")
        return value
    return parse


def distinct_list(text: str, what: str, parse, *, allow_empty: bool = False) -> tuple:
    """argparse helper: the comma-separated items of ``text``, each read by ``parse`` (an
    argparse type such as :func:`positive_int`), none repeated; at least one unless
    ``allow_empty``."""
    items = [t.strip() for t in str(text).split(",")]
    items = [] if items == [""] else items
    if "" in items:  # "5,,6" or "5,": a slip, not the list without it
        raise argparse.ArgumentTypeError(f"must not have an empty item, got {text!r}")
    if not items and not allow_empty:
        raise argparse.ArgumentTypeError(f"must list at least one {what}")
    values = tuple(parse(t) for t in items)
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"must not repeat a {what}, got {text!r}")
    return values


def add_force_option(parser: argparse.ArgumentParser) -> None:
    """``--force``: run past the work caps of :mod:`planner.resources` (never past memory
    or a day of estimated work)."""
    parser.add_argument(
        "--force", action="store_true",
        help="run even when the estimated work is over the cap of planner.resources (a run "
             "that does not fit in memory, or is estimated at over a day, is still refused)")


def add_scenario_option(parser: argparse.ArgumentParser) -> None:
    """``--scenario FILE``: a TOML file of Scenario fields (or a saved plan/result JSON)."""
    parser.add_argument(
        "--scenario", metavar="FILE.toml", default=None,
        help="engagement to use instead of the paper's: a TOML file whose keys are Scenario "
             "field names (e.g. a_max = 3.0, sensing_radius = 5.0; see docs/model.md), or a "
             "JSON result or plan that holds a 'scenario' object")


def add_vehicle_option(parser: argparse.ArgumentParser) -> None:
    """``--vehicle NAME|FILE.toml``: the vehicle profile the scenario flies under."""
    from planner.model.vehicle import BUILTIN

    parser.add_argument(
        "--vehicle", metavar="NAME|FILE.toml", type=vehicle_arg, default=None,
        help=f"the vehicle's limits: a built-in profile ({', '.join(BUILTIN)}: the "
             "autopilots' stock parameters, docs/model.md §3.6) or a TOML file with a [vehicle] "
             "table; it goes into the scenario (and so into saved plans and results). "
             "Default: the scenario's, the paper's point mass of v_max, a_max")
    parser.add_argument(
        "--tracking-margin", metavar="E", type=nonnegative_float, default=None,
        help="[m] the tracking margin of the certificate: the simulated flight (the real "
             "vehicles' reference) keeps d_safe + 2E between UAVs and ground_clearance + E "
             "above the ground, so vehicles that stay within E of their reference keep "
             "d_safe (docs/model.md §3.7). Default: the scenario's, else the vehicle "
             "profile's (0 for the point mass)")


def vehicle_arg(text: str):
    """argparse type of ``--vehicle``: :func:`planner.model.vehicle.vehicle_profile`."""
    from planner.model.vehicle import vehicle_profile

    try:
        return vehicle_profile(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(" ".join(str(exc).split())) from None


def scenario_from(args: argparse.Namespace, **overrides):
    """The scenario of ``args.scenario`` (the paper's if none), under ``args.vehicle`` when
    given, with ``overrides`` applied (``None`` values are skipped)."""
    from planner.model.scenario import Scenario, load_scenario

    path = getattr(args, "scenario", None)
    if path is not None and path == "":
        raise UsageError("--scenario must not be empty")
    try:
        sc = load_scenario(path) if path else Scenario()
    except ValueError as exc:
        raise UsageError(f"--scenario: {exc}") from None
    if getattr(args, "vehicle", None) is not None:
        try:
            sc = sc.replace(vehicle=args.vehicle)
        except ValueError as exc:
            raise UsageError(f"--vehicle: {exc}") from None
    sc = with_margin(sc, getattr(args, "tracking_margin", None))
    changes = {k: v for k, v in overrides.items() if v is not None}
    if not changes:
        return sc
    try:
        return sc.replace(**changes)
    except ValueError as exc:
        options = ", ".join(f"--{k.replace('_', '-')}" for k in changes)
        raise UsageError(f"{options}: {exc}") from None


def with_margin(sc, margin):
    """``sc`` with ``--tracking-margin`` ``margin`` (``None``: as it is); one
    :class:`UsageError` line naming the option if the scenario cannot keep it."""
    if margin is None:
        return sc
    try:
        return sc.replace(tracking_margin=margin)
    except ValueError as exc:
        raise UsageError(f"--tracking-margin: {exc}") from None


#: File suffixes a figure option takes (matplotlib picks the format by it).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff",
                   ".webp")


def output_path(option: str, value: str | None, *, directory: bool = False,
                figure: bool = False) -> Path | None:
    """Check an output path before any work: ``None`` passes, ``'-'`` is stdout (files only),
    otherwise the parent folder must exist and be writable (on a read-write file system) and
    the path must not be an existing folder, device, socket or pipe (or, with ``directory``,
    an existing file). With ``figure`` the path must end in one of :data:`FIGURE_SUFFIXES`
    (matplotlib would otherwise append ``.png`` to it) and ``'-'`` is refused."""
    if figure and value is not None:
        if value == "-":
            raise UsageError(f"{option} needs a file path, not '-'")
        if value and Path(value).suffix.lower() not in FIGURE_SUFFIXES:
            raise UsageError(f"{option} {value!r} must end in one of "
                             f"{', '.join(FIGURE_SUFFIXES)} (the figure's format)")
    if value is None or (value == "-" and not directory):
        return None if value is None else Path("-")
    if value == "":
        raise UsageError(f"{option} must not be empty")
    if "\0" in value:
        raise UsageError(f"{option} must not contain a NUL character")
    path = Path(value)
    _check_name_lengths(option, value, path, directory)
    if path.exists() and not (path.is_dir() if directory else path.is_file()) \
            and not (not directory and path.is_dir()):
        if directory and path.is_file():
            raise UsageError(f"{option} {value!r} is a file, not a folder")
        raise UsageError(f"{option} {value!r} exists and is not a "
                         f"{'folder' if directory else 'regular file'} (a device, socket or "
                         "pipe is not written to)")
    if directory:
        if path.exists() and not path.is_dir():
            raise UsageError(f"{option} {value!r} exists and is not a folder")
        probe = path if path.exists() else _existing_parent(path)
        if not probe.is_dir():
            what = "a file, not a folder" if probe.is_file() else "not a folder"
            raise UsageError(f"{option} {value!r}: {str(probe)!r} is {what}")
    else:
        if path.is_dir():
            raise UsageError(f"{option} {value!r} is a folder, not a file")
        probe = path.parent if str(path.parent) else Path(".")
        if not probe.is_dir():
            # the nearest part of the path that exists: a file there cannot hold a folder
            block = next((a for a in (probe, *probe.parents) if a.exists()), None)
            if block is not None and not block.is_dir():
                raise UsageError(f"{option} {value!r}: {str(block)!r} is a file, not a folder")
            raise UsageError(f"{option} {value!r}: folder {str(probe)!r} does not exist")
        if path.exists() and not os.access(path, os.W_OK):
            raise UsageError(f"{option} {value!r} is not writable")
    if not os.access(probe, os.W_OK) or _read_only_fs(probe) or not _can_create(probe):
        raise UsageError(f"{option} {value!r}: folder {str(probe)!r} is not writable")
    return path


def _check_name_lengths(option: str, value: str, path: Path, directory: bool) -> None:
    """Every name along ``path`` within the file system's limit, a file's with the room of
    the temporary file written beside it (``planner.io.atomic_write``: ``.NAME.`` + 8
    characters + the suffix); else a name the write would refuse only after the work."""
    try:
        limit = os.pathconf(path.absolute().parent, "PC_NAME_MAX")
    except (OSError, ValueError):  # the folder does not exist yet: the common limit
        limit = 255
    parts = path.parts
    for i, part in enumerate(parts):
        extra = 0 if directory or i < len(parts) - 1 else 10 + max(len(path.suffix), 4)
        if len(part.encode()) + extra > limit:
            raise UsageError(f"{option} {value!r}: the name {part[:24]!r}... is "
                             f"{len(part.encode())} bytes, over the {limit - extra} this file "
                             "system allows" + (" beside the temporary file written first"
                                                if extra else ""))


def _can_create(folder: Path) -> bool:
    """Whether a file can be created (and removed) in ``folder``: /proc and /sys pass
    ``os.access`` for root but refuse new files, which would fail only after the work."""
    import tempfile

    try:
        fd, name = tempfile.mkstemp(prefix=".swarmbarrier-probe.", dir=folder)
    except OSError:
        return False
    os.close(fd)
    try:
        os.unlink(name)
    except OSError:
        pass
    return True


def emit(json_option: str | None, doc: dict, text: Callable[[], str]) -> None:
    """The output rule of every CLI: ``--json -`` prints ``doc`` as JSON on stdout and
    nothing else; otherwise ``text()`` is printed and, with ``--json PATH``, ``doc`` is also
    written to ``PATH`` (atomically)."""
    import json

    from planner.io import to_jsonable, write_json

    if json_option == "-":
        json.dump(to_jsonable(doc), sys.stdout, indent=1)
        print()
        return
    print(text())
    if json_option:
        write_json(json_option, doc)


def _read_only_fs(folder: Path) -> bool:
    """Whether ``folder`` is on a file system mounted read-only (``os.access`` says writable
    there for root)."""
    try:
        return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):
        return False


def _existing_parent(path: Path) -> Path:
    for parent in path.absolute().parents:
        if parent.exists():
            return parent
    return Path("/")  # pragma: no cover

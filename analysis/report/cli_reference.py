"""The CLI reference, generated from each command's own ``--help`` so it cannot drift."""

from __future__ import annotations

import contextlib
import importlib
import io

__all__ = ["COMMANDS", "help_text", "markdown"]

#: every command-line entry point, with what it is for (one line each)
COMMANDS = {
    "planner.solve": "layouts, their metrics and bounds; the main job",
    "planner.simulate": "one algorithm or a saved plan over many trials",
    "planner.verify": "a ground mission flown by RotorPy's multirotor model (the dynamics extra)",
    "analysis.table1": "the paper's Table 1 and Figures 9-10, ours beside the paper's",
    "analysis.compare": "heuristic against optimal coverage, against the bounds",
    "analysis.safety_study": "collisions, separation and limits over sizes and start boxes",
    "analysis.sensitivity": "Sobol indices or Morris screening of the outcomes",
    "analysis.faults_study": "the barrier at arrival after losing UAVs",
    "analysis.bench": "executor speed per trial, per UAV-step and per neighbour",
    "analysis.records_check": "the compact layout against the circle-packing records",
    "analysis.nlp_scale": "time and quality of the layout NLPs over N",
    "analysis.figures.coverage_time": "coverage over time against its bound",
    "analysis.report.verify_study": "the verification page's RotorPy flights of the default "
                                    "ground missions",
    "analysis.report": "regenerates the results pages and README's numbers",
}


def help_text(module: str) -> str:
    """What ``python -m module --help`` prints, from the module's own parser."""
    found = importlib.import_module(module)
    main = getattr(found, "main", None) or importlib.import_module(f"{module}.cli").main
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        main(["--help"])
    return out.getvalue().rstrip()


def markdown() -> str:
    """One section per command: what it is for, then its ``--help``."""
    parts = []
    for module, what in COMMANDS.items():
        parts.append(f"## `python -m {module}`\n\n{what[0].upper()}{what[1:]}.\n\n"
                     f"```text\n{help_text(module)}\n```\n")
    return "\n".join(parts)

"""The README: an entry page under 12 KB that opens with the two commands, and whose Python
example runs as printed and says what it claims."""

from __future__ import annotations

import contextlib
import io
import math
import re
from pathlib import Path

import pytest

PATH = Path(__file__).resolve().parents[1] / "README.md"
README = PATH.read_text(encoding="utf-8")


def test_readme_is_an_entry_page():
    assert PATH.stat().st_size <= 12 * 1024


def test_readme_opens_with_the_two_commands():
    blocks = re.findall(r"```bash\n(.*?)```", README, re.S)[:2]
    assert "pip install -e ." in blocks[0] and "planner.solve --n 20" in blocks[0]
    assert "pip install -e '.[test]'" in blocks[1] and "python -m pytest" in blocks[1]


def test_facade_example_is_four_lines_and_flies_a_full_barrier():
    section = README[README.index("## From Python"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len(code.strip().splitlines()) == 4
    out, env = io.StringIO(), {}
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), env)
    coverage = float(out.getvalue())
    ceiling = 100 * math.pi / (2 * math.sqrt(3))  # disjoint disks over their Voronoi cells
    assert ceiling - 1e-6 < coverage <= ceiling + 1e-9  # every UAV came to rest on its slot
    # the plan it made is the compact layout of the same seed, and trial 0 starts where the
    # plan's assignment was computed
    from planner.layouts.build import build_layout
    from planner.model.scenario import Scenario

    p = env["p"]
    assert (p.layout.slots_plane == build_layout(Scenario(), "compact", 20, seed=0)
            .slots_plane).all()


def test_facade_names_survive_the_modules_beneath_them():
    import importlib

    import planner

    importlib.import_module("planner.plans")  # a submodule import must not shadow plan()
    from planner import fly, plan

    assert callable(plan) and plan.__module__ == "planner.facade"
    assert callable(fly) and fly.__module__ == "planner.facade"


@pytest.mark.parametrize("call, name", [
    (lambda: __import__("planner").plan(0), "n"),
    (lambda: __import__("planner").plan(5, method="ring"), "method"),
    (lambda: __import__("planner").plan(5, scenario=3), "scenario"),
    (lambda: __import__("planner").fly("plan.json"), "plan"),
])
def test_facade_bad_input_names_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()

"""The README's Python example runs as printed and says what it claims."""

from __future__ import annotations

import contextlib
import io
import math
import re
from pathlib import Path

import numpy as np

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def test_api_example_flies_a_full_barrier():
    section = README[README.index("## The Python API"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len(code.strip().splitlines()) <= 14
    out, env = io.StringIO(), {}
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), env)
    coverage, full = map(float, out.getvalue().split())
    ceiling = 100 * math.pi / (2 * math.sqrt(3))  # disjoint disks of the Voronoi reference
    assert coverage <= ceiling + 1e-9
    assert coverage > ceiling - 1e-6  # every UAV reached its slot
    # the time it prints is what the trials took, and no faster than the rest-to-rest bound
    from planner.bounds.makespan import rest_makespan_for

    res, sc = env["result"], env["sc"]
    took = res.hover_step.max(axis=1) * sc.dt
    assert full == np.mean(took) or abs(full - np.mean(took)) < 1e-9
    for k in range(res.batch):
        bound = rest_makespan_for(sc, res.start[k], env["layout"].slots_world).time_s
        assert bound <= took[k] <= 1.25 * bound


def test_readme_opens_with_the_two_commands():
    blocks = re.findall(r"```bash\n(.*?)```", README, re.S)[:2]
    assert "pip install -e ." in blocks[0] and "planner.solve --n 20" in blocks[0]
    assert "pip install -e '.[test]'" in blocks[1] and "pytest" in blocks[1]

"""Start-up of the commands: a plain simulate or solve imports only what its path needs (no
pandas, no scipy.spatial on a small dense run), the start-up simulate prints counts everything
the command did before its first trial, and the all-pairs nearest-neighbour distances that
keep scipy.spatial out of a small swarm's metrics equal the k-d tree's bit for bit."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

_PROBE = """
import json, sys
from {module} import main
rc = main({argv!r})
loaded = [m for m in ("pandas", "pyarrow", "scipy.spatial", "scipy.optimize", "numba", "cvxpy")
          if m in sys.modules]
import analysis.experiment.runner  # the experiment runner does load pandas: the probe sees it
print("@@" + json.dumps({{"rc": rc, "loaded": loaded, "after_runner": "pandas" in sys.modules}}))
"""


def _loaded(module: str, argv: list[str]) -> dict:
    """Run ``module.main(argv)`` in a fresh interpreter; the heavy modules it left loaded."""
    out = subprocess.run([sys.executable, "-c", _PROBE.format(module=module, argv=argv)],
                         capture_output=True, text=True, check=True, timeout=600).stdout
    return json.loads(next(x for x in out.splitlines() if x.startswith("@@"))[2:])


@pytest.mark.parametrize("argv, compiled", [
    (["--n", "15", "--trials", "3"], True),  # the default: the compiled hybrid kernel
    (["--n", "6", "--trials", "2", "--algorithm", "pure-pso"], False),  # numpy, dense pairs
    (["--n", "6", "--trials", "2", "--algorithm", "hybrid-unfiltered", "--horizon", "5"],
     True),
])
def test_a_plain_simulate_loads_neither_pandas_nor_scipy_spatial(argv, compiled):
    got = _loaded("planner.simulate", argv)
    assert got["rc"] == 0
    assert not {"pandas", "pyarrow", "scipy.spatial"} & set(got["loaded"]), got
    assert ("numba" in got["loaded"]) == compiled
    assert got["after_runner"]  # the probe would have seen pandas


def test_a_small_solve_loads_no_pandas_and_no_cvxpy():
    """``solve --n 20`` needs scipy.optimize (the assignment), which itself imports
    scipy.spatial; pandas (the experiment store) it never needs, nor cvxpy: its makespan
    bound is settled without the reachability SOCP."""
    got = _loaded("planner.solve", ["--n", "20"])
    assert got["rc"] == 0 and not {"pandas", "pyarrow", "cvxpy"} & set(got["loaded"]), got
    assert "scipy.optimize" in got["loaded"] and got["after_runner"]


#: planner.simulate's clock replaced by one that reads 1, 2, 3, ... ms, one tick per reading:
#: the accounting is checked in readings, exactly, whatever the machine's speed or load
_TIMED = """
import json, sys, types
import planner.simulate as s
ticks = [0]
def clock():
    ticks[0] += 1
    return ticks[0] * 1e-3
s.time = types.SimpleNamespace(perf_counter=clock)
calls = []
real = s.start_up
def spy(*a, **k):
    calls.append({"since": k.get("since"), "engine": "planner.executor.engine" in sys.modules})
    value = real(*a, **k)
    calls.append(ticks[0])  # start_up's last reading
    return value
s.start_up = spy
import io, contextlib
buf = io.StringIO()
with contextlib.redirect_stdout(buf):
    rc = s.main(["--n", "4", "--trials", "2", "--json", "-"])
doc = json.loads(buf.getvalue())
print("@@" + json.dumps({"rc": rc, "startup": doc["startup_s"],
                         "trials": doc["wall_s_per_trial"] * 2, "readings": ticks[0],
                         "since": calls[0]["since"], "engine_before": calls[0]["engine"],
                         "last_start_up_reading": calls[1]}))
"""


def test_the_printed_start_up_counts_what_the_command_did_before_its_trials():
    """It counts from the command's first reading of the clock, so the imports and checks
    made before :func:`start_up` is called (the executor's modules are imported by the
    resource check) are in it, and it ends at start_up's last reading; the trials come
    after it."""
    out = subprocess.run([sys.executable, "-c", _TIMED], capture_output=True, text=True,
                         check=True, timeout=600).stdout
    got = json.loads(next(x for x in out.splitlines() if x.startswith("@@"))[2:])
    assert got["rc"] == 0
    assert got["since"] == pytest.approx(1e-3)  # main's first reading: the command's start
    assert got["engine_before"]  # the resource check had imported the executor already
    assert got["startup"] == pytest.approx((got["last_start_up_reading"] - 1) * 1e-3)
    # the trials are timed after start-up, within the readings the command made
    assert got["startup"] + got["trials"] <= got["readings"] * 1e-3


def _tree_nearest(p):
    from scipy.spatial import cKDTree

    return cKDTree(p).query(p, k=2)[0][:, 1]


def test_all_pairs_nearest_distances_equal_the_k_d_trees_bit_for_bit():
    from planner.model.geometry import DENSE_NEAREST_MAX, nearest_neighbour_distance

    rng = np.random.default_rng(7)
    for t in range(600):
        n, d = int(rng.integers(2, DENSE_NEAREST_MAX + 1)), int(rng.integers(1, 4))
        if t % 3 == 0:
            p = rng.normal(size=(n, d)) * rng.uniform(0.1, 1e3)
        elif t % 3 == 1:  # a coarse grid: ties and coincident points
            p = np.round(rng.uniform(-5, 5, (n, d)), 1)
        else:  # far from the origin: cancellation in the differences
            p = rng.uniform(-1, 1, (n, d)) * 1e-3 + rng.uniform(-1e4, 1e4)
        assert np.array_equal(nearest_neighbour_distance(p), _tree_nearest(p)), (t, n, d)
    # a hexagonal barrier at exactly 2 R_s: the disjointness test of union_area sees 4.0
    from planner.layouts.lattice import hex_points

    for spacing in (4.0, 4.000000001, 3.3):
        p = hex_points(40, spacing) + rng.uniform(-1e3, 1e3, 2)
        assert np.array_equal(nearest_neighbour_distance(p), _tree_nearest(p))

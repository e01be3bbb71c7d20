"""``python -m analysis.bench_startup`` — what a process pays before its first trial.

Two measurements, each in fresh processes (a start-up is paid once per process, so it can only
be measured in a new one), as CPU time (``time.process_time`` of the process, or the
``getrusage`` of a finished child: user + system) beside wall time, since the wall time of a
loaded machine measures the other work as much as this one:

- *commands*: ``planner.simulate --n 15 --trials 50`` and ``planner.solve --n 20`` as whole
  processes: CPU and wall time, the start-up the command prints (simulate's "start-up, once"
  line), and which heavy modules it loaded (``pandas``, ``scipy.spatial``, ``numba`` ...);
- *numba's cache, per function*: in one process, ``import numba``, then the first call of a
  tiny cached ``@njit`` function (numba's one-off set-up of its compilation target, which
  every process that loads any cached function pays, plus that function's load), then a
  second tiny cached function (one function's own load), then the project's kernel
  (:func:`planner.executor.compiled.warm_up`: its own load, after the set-up) and the cost of
  one more call of it (type dispatch on its record arguments). A second process loads the
  kernel first, so the set-up lands on it: the kernel's load then costs what the tiny
  function's first call costs plus the kernel's own share. A third imports what the set-up
  imports one by one (scipy.linalg, which numba imports to check for BLAS; numba's typing
  of cffi, with cffi's C parser) before the tiny function's first call takes the rest.

The tiny functions live in a temporary folder, compiled by one more process before the
measurement, so that what is timed is a load from numba's cache. The kernel must be in its
cache already (any earlier run of the compiled kernel on this machine puts it there); a
process that has to compile it reports ``compiled`` and its time is not a load.
Best (least CPU) of ``--repeat`` processes per measurement.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time

from planner.cli import Parser, emit, output_path, ranged_int, run_main

__all__ = ["main", "startup_report", "format_report", "COMMANDS", "HEAVY_MODULES"]

#: The commands timed as whole processes: ``(module, argv)``.
COMMANDS = (("planner.simulate", ("--n", "15", "--trials", "50")),
            ("planner.solve", ("--n", "20")))
#: Modules whose presence a command's report lists (loaded or not).
HEAVY_MODULES = ("pandas", "pyarrow", "scipy", "scipy.spatial", "scipy.optimize", "numba",
                 "matplotlib", "cvxpy", "casadi")
MAX_REPEAT = 20

_TINY = '''
from numba import njit


@njit(cache=True)
def first(x):
    return x + 1.0


@njit(cache=True)
def second(x):
    return x * 2.0
'''

_COMMAND_CHILD = '''
import json, sys
from {module} import main
rc = main({argv!r})
sys.stdout.flush()
print("@@" + json.dumps([m for m in {heavy!r} if m in sys.modules]))
sys.exit(rc)
'''

_NUMBA_CHILD = '''
import json, sys, time
clock = time.process_time
out = {{}}
t = clock(); w = time.perf_counter()
import numba
out["numba_import"] = clock() - t
sys.path.insert(0, {tiny_dir!r})


def tiny():
    import tiny_cached
    t = clock(); tiny_cached.first(1.0); out["tiny_first"] = clock() - t
    t = clock(); tiny_cached.second(1.0); out["tiny_second"] = clock() - t
    out["tiny_compiled"] = bool(tiny_cached.first.stats.cache_misses
                                or tiny_cached.second.stats.cache_misses)


def split():
    # what numba's set-up imports, one by one: scipy.linalg (numba checks that BLAS is
    # there), numba's typing of cffi (cffi and its C parser), then every other registry
    t = clock(); import scipy.linalg.cython_blas; out["setup_scipy_linalg"] = clock() - t
    t = clock(); import numba.core.typing.cffi_utils; out["setup_cffi"] = clock() - t


def kernel():
    t = clock()
    from planner.executor.compiled import hybrid
    out["kernel_module_import"] = clock() - t
    from planner.executor import compiled
    t = clock(); compiled.warm_up(); out["kernel_load"] = clock() - t
    out["kernel_compiled"] = bool(hybrid.advance.stats.cache_misses)
    out["kernel_entries"] = len(hybrid.advance.signatures)
    import numpy as np
    from planner.executor.compiled import layout as lay
    n, m = 2, 1
    f2, i1 = np.zeros((n, 3)), np.zeros(n, np.int64)
    args = (lay.Trial(f2, f2.copy(), np.zeros(n, np.int8), f2.copy(), f2.copy(), i1,
                      i1.copy(), i1.copy(), np.zeros(m), np.zeros((n, n))),
            lay.Inputs(f2.copy(), np.zeros((m, 3)), np.zeros((1, n, 3))),
            lay.Params(np.zeros(lay.N_FLOAT), np.zeros(lay.N_INT, np.int64)),
            lay.Tally(np.zeros(lay.N_COUNTS, np.int64), np.zeros(lay.N_EXTREMES)),
            1, 0, np.empty((0, n, 3)))
    k = 200
    t = clock()
    for _ in range(k):
        hybrid.advance(*args)
    out["kernel_call"] = (clock() - t) / k


for part in {order!r}:
    dict(tiny=tiny, kernel=kernel, split=split)[part]()
out["total"] = clock()
out["wall"] = time.perf_counter() - w
print("@@" + json.dumps(out))
'''


def _child(code: str, env=None) -> tuple[dict | list, float, float, str]:
    """Run ``python -c code``; returns (its ``@@`` JSON, CPU [s], wall [s], its stdout)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    w = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, check=False)
    wall = time.perf_counter() - w
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"child failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    lines = proc.stdout.splitlines()
    data = json.loads(next(x for x in reversed(lines) if x.startswith("@@"))[2:])
    return data, cpu, wall, proc.stdout


def _printed_startup(stdout: str) -> float | None:
    """The start-up [s] a simulate prints ("start-up, once ...: X s"), or None."""
    for line in stdout.splitlines():
        if line.startswith("start-up, once"):
            return float(line.rsplit(":", 1)[1].split()[0])
    return None


def time_command(module: str, argv, repeat: int) -> dict:
    """Best (least CPU) of ``repeat`` processes of ``python -m module argv``."""
    code = _COMMAND_CHILD.format(module=module, argv=list(argv), heavy=HEAVY_MODULES)
    runs = []
    for _ in range(repeat):
        loaded, cpu, wall, stdout = _child(code)
        runs.append({"cpu_s": cpu, "wall_s": wall, "printed_startup_s": _printed_startup(stdout),
                     "loaded": loaded})
    best = min(runs, key=lambda r: r["cpu_s"])
    return {"command": " ".join(["python -m", module, *argv]), **best,
            "wall_s_all": [r["wall_s"] for r in runs], "cpu_s_all": [r["cpu_s"] for r in runs]}


def _tiny_module(folder: str) -> None:
    """Write the tiny cached functions to ``folder`` and compile them into numba's cache."""
    with open(os.path.join(folder, "tiny_cached.py"), "w", encoding="utf-8") as fh:
        fh.write(_TINY)
    subprocess.run([sys.executable, "-c", "import tiny_cached as t; t.first(1.0); "
                    "t.second(1.0)"], cwd=folder, check=True, capture_output=True)


def time_numba_cache(repeat: int) -> dict:
    """numba's cost per cached function (:data:`_NUMBA_CHILD`), tiny functions first and
    kernel first; best (least CPU) of ``repeat`` processes each."""
    from planner.executor import compiled

    compiled.warm_up()  # the kernel in the cache (compiled here if it never was)
    out = {}
    with tempfile.TemporaryDirectory(prefix="swarmbarrier-startup-") as folder:
        _tiny_module(folder)
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        for order in (("tiny", "kernel"), ("kernel", "tiny"), ("split", "tiny")):
            runs = [_child(_NUMBA_CHILD.format(tiny_dir=folder, order=order), env=env)
                    for _ in range(repeat)]
            data, cpu, wall, _ = min(runs, key=lambda r: r[1])
            out["_then_".join(order) + "_first"] = {**data, "process_cpu_s": cpu,
                                                    "process_wall_s": wall}
    return out


def startup_report(repeat: int = 3) -> dict:
    """Every measurement of this module (see its docstring)."""
    return {"commands": [time_command(m, argv, repeat) for m, argv in COMMANDS],
            "numba_cache": time_numba_cache(repeat),
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def format_report(report: dict) -> str:
    """Human-readable report of :func:`startup_report`."""
    lines = ["whole processes (best CPU of the repeats; wall of every repeat):"]
    for c in report["commands"]:
        printed = ("" if c["printed_startup_s"] is None
                   else f", prints start-up {c['printed_startup_s']:.2f} s")
        walls = ", ".join(f"{w:.2f}" for w in c["wall_s_all"])
        lines += [f"  {c['command']}: CPU {c['cpu_s']:.2f} s, wall {walls} s{printed}",
                  f"    loaded: {', '.join(c['loaded']) or '-'}"]
    cache = report["numba_cache"]
    t, k = cache["tiny_then_kernel_first"], cache["kernel_then_tiny_first"]
    s = cache["split_then_tiny_first"]
    ms = 1e3
    lines += [
        "numba's cache, CPU per step of one process [ms]:",
        f"  import numba                                   {t['numba_import'] * ms:7.1f}",
        f"  first cached function (tiny; numba's set-up)   {t['tiny_first'] * ms:7.1f}",
        f"  second tiny cached function (its own load)     {t['tiny_second'] * ms:7.1f}",
        f"  import of the kernel's modules                 {t['kernel_module_import'] * ms:7.1f}",
        f"  the kernel after the set-up (its own load)     {t['kernel_load'] * ms:7.1f}"
        f"   ({t['kernel_entries']} signature)",
        f"  one more call of the kernel (dispatch)         {t['kernel_call'] * ms:7.3f}",
        f"  the kernel loaded first (set-up + its load)    {k['kernel_load'] * ms:7.1f}",
        f"  a tiny function after it                       {k['tiny_first'] * ms:7.1f}",
        "numba's set-up, by what it imports:",
        f"  scipy.linalg (numba's BLAS check)              {s['setup_scipy_linalg'] * ms:7.1f}",
        f"  numba's cffi typing (cffi, pycparser)          {s['setup_cffi'] * ms:7.1f}",
        f"  the rest (a tiny function's first call after)  {s['tiny_first'] * ms:7.1f}",
    ]
    if t["kernel_compiled"] or k["kernel_compiled"] or t["tiny_compiled"]:
        lines.append("  (a process compiled instead of loading: these are not load times)")
    load = report.get("load_average")
    if load:
        lines.append(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return "\n".join(lines)


def _parser() -> Parser:
    p = Parser(prog="python -m analysis.bench_startup", description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=ranged_int(1, MAX_REPEAT), default=3,
                   help=f"processes per measurement, least CPU kept (1 .. {MAX_REPEAT})")
    p.add_argument("--json", metavar="PATH", help="write the report as JSON ('-' = stdout)")
    return p


def main(argv: list[str] | None = None) -> int:
    return run_main(_parser(), _main, argv)


def _main(args) -> int:
    output_path("--json", args.json)
    report = startup_report(repeat=args.repeat)
    emit(args.json, {"repeat": args.repeat, **report}, lambda: format_report(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

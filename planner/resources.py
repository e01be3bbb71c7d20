"""Resource guards: what a run will cost, checked before it starts.

The batched executor (:func:`planner.executor.engine.run`) keeps, per trial, a few arrays over
the UAV pairs (the start-conflict count, the Gram-matrix pair sums, the safety filter's pair
lists), so its peak memory grows with ``batch * n^2`` and its work with
``batch * n^2 * steps`` (*pair-steps*). Measured with ``tracemalloc`` on the hybrid, the
baselines and planned flight (batch 1..20, n 50..800, 20..504 steps), the executor's own
arrays peak at 103..152 bytes per ``batch * n^2`` (about 105 at n >= 400, up to 152 for
planned flight at n = 100) on top of a process of about 100 MB (interpreter, numpy, scipy:
``ru_maxrss`` 147 MB after a run at n = 800). The model below rounds up:

    peak bytes ~= 100 MB + 160 B * batch * n^2 + 2 kB * batch * n
                  (+ 24 B * batch * n * (steps + 1) with record=True, the trajectory)

and the measured speed was 2e6 .. 6e6 pair-steps per second on one loaded core.

- :func:`available_bytes` — memory this process may still use: ``MemAvailable`` of
  ``/proc/meminfo`` (``os.sysconf`` elsewhere), lowered to a cgroup limit if one is set.
- :func:`check_run` — refuses (``ValueError``) a run whose peak does not fit, saying what
  would fit; with ``force=False`` also a run above :data:`MAX_PAIR_STEPS` pair-steps or
  :data:`MAX_STEPS` steps (the CLIs' ``--force`` lifts these two caps, never the memory one
  nor :data:`DAY_PAIR_STEPS`, a day of work at the fastest measured rate).

Trials are independent (each has its own generator, and a batch's results for a trial do not
depend on the other trials), so a run that does not fit can be split over trials with no
change of any number: run the chunks with ``trial_rngs(seed, n, size, start=k)``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from planner.model import checks

__all__ = ["BASE_BYTES", "PAIR_BYTES", "UAV_BYTES", "TRAJECTORY_BYTES", "MAX_PAIR_STEPS",
           "MAX_STEPS", "RunCost", "run_cost", "available_bytes", "check_run", "max_trials",
           "max_n", "format_bytes", "PAIR_STEPS_PER_S", "DAY_PAIR_STEPS", "MAX_LAYOUT_N",
           "MAX_NLP_N", "NLP_SECONDS_PER_ITERATION", "NLP_ITERATIONS_MIN",
           "NLP_SECONDS_AT_CAP", "NLP_GROWTH", "DAY_S", "nlp_seconds",
           "nlp_day_n", "check_nlp_total", "check_layout_size", "check_work"]

BASE_BYTES = 100e6  #: [B] the process before any array (interpreter, numpy, scipy)
PAIR_BYTES = 160.0  #: [B] per UAV pair per trial (measured 103..152)
UAV_BYTES = 2048.0  #: [B] per UAV per trial (state, masks, law state)
TRAJECTORY_BYTES = 24.0  #: [B] per UAV per trial per recorded step (x, y, z float64)
#: On the executor's sparse pair path (``run(pairs=...)``) a UAV holds pair entries only for
#: its neighbours within the law's range: the model counts at most this many per UAV (the
#: scaled engagements have 20-30 on average; the cap leaves room for a crowd at T1). Measured
#: peak at n = 10 000, sensing radius 20 m, planned flight: 0.21 GB.
SPARSE_NEIGHBOURS = 1000
#: Work cap [pair-steps] of a run without ``--force``: at the measured 2e6 .. 6e6 pair-steps
#: per second, 30 .. 80 minutes.
MAX_PAIR_STEPS = 1e10
#: [1/s] the fastest measured executor rate (the 6e6 end of the range above)
PAIR_STEPS_PER_S = 6e6
#: Most UAV-pair-steps of one job even with ``--force``: a day at that rate (``--force``
#: lifts :data:`MAX_PAIR_STEPS`, never this)
DAY_S = 86400.0  #: [s] the longest job a guard lets through, even with ``--force``
DAY_PAIR_STEPS = DAY_S * PAIR_STEPS_PER_S
#: Step cap without ``--force`` (about 1 ms of per-step overhead each: ~20 minutes).
MAX_STEPS = 1_000_000
#: Largest layout the planner builds without ``--force`` (lattice methods and bounds: the
#: rest-to-rest makespan bound is an ``n x n`` assignment problem).
MAX_LAYOUT_N = 2000
#: Largest ``compact`` / ``capture`` NLP without ``--force``: the sizes whose default search
#: (near-pair NLPs from n = 201, docs/model.md §8.5) was measured within about a minute here
#: (``python -m analysis.nlp_scale``, seed 0, one core of the quiet 2-core machine: compact
#: n = 250..900 in 1.3..35 s, capture n = 250..800 in 11..41 s, its compact seed included).
#: Above them the rounds vary more: compact n = 1000 took 129 s (8 trust-region rounds).
MAX_NLP_N = {"compact": 900, "capture": 800}
#: The day guard (:func:`nlp_seconds`), which ``--force`` never lifts, estimates one default
#: search at ``n`` as ``NLP_ITERATIONS_MIN`` IPOPT iterations of
#: ``NLP_SECONDS_PER_ITERATION[m] * (n / MAX_NLP_N[m]) ** NLP_GROWTH`` seconds each. Measured
#: with ``python -m analysis.nlp_scale`` (seed 0, the default scenario, 2 quiet cores):
#: compact 5.9 s in 200 iterations at n = 450, 37.2 s in 467 at 900 and 47.9 s in 233 at
#: 1800; capture 45.0 s in 1566 at 400 and 42.2 s in 568 at 800. One iteration's time grew
#: as n^1.44 and n^1.37 up to the caps and n^1.37 from 900 to 1800; the iteration count
#: went both ways (a capture search includes a compact one, so it makes at least as many).
#: So: the time per iteration at the cap, the least growth, the fewest iterations seen --
#: an estimate that errs short (1800 in 41 s estimated, 47.9 s measured).
NLP_SECONDS_PER_ITERATION = {"compact": 37.2 / 467, "capture": 42.2 / 568}  #: [s] at the cap
NLP_ITERATIONS_MIN = 200
NLP_GROWTH = 1.37
#: [s] the estimate at the cap of :data:`MAX_NLP_N`
NLP_SECONDS_AT_CAP = {m: s * NLP_ITERATIONS_MIN for m, s in NLP_SECONDS_PER_ITERATION.items()}


@dataclass(frozen=True)
class RunCost:
    """Estimated cost of one executor run."""

    batch: int
    n: int
    steps: int
    peak_bytes: float  #: [B]
    pair_steps: float  #: [-] batch * max(n^2, n) * steps


def run_cost(batch: int, n: int, steps: int, *, record: bool = False,
             sparse: bool = False) -> RunCost:
    """The memory and work model of the module docstring for ``batch`` trials of ``n`` UAVs
    over ``steps`` steps; with ``sparse`` the pairs per UAV are at most
    :data:`SPARSE_NEIGHBOURS` instead of ``n``."""
    batch = checks.count("batch", batch)
    n = checks.count("n", n)
    steps = checks.count("steps", steps, minimum=0)
    partners = min(n, SPARSE_NEIGHBOURS) if sparse else n
    peak = BASE_BYTES + PAIR_BYTES * batch * n * partners + UAV_BYTES * batch * n
    if record:
        peak += TRAJECTORY_BYTES * batch * n * (steps + 1)
    return RunCost(batch, n, steps, float(peak), float(batch) * max(n * partners, n) * steps)


def _meminfo_available() -> float | None:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_free() -> float | None:
    for limit, usage in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                         ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                          "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            with open(limit) as fh:
                text = fh.read().strip()
            if text == "max":
                return None
            with open(usage) as fh:
                used = float(fh.read().strip())
            lim = float(text)
            if lim >= 2**60:  # cgroup v1's "no limit"
                return None
            return max(lim - used, 0.0)
        except (OSError, ValueError):
            continue
    return None


def available_bytes() -> float:
    """Memory [B] this process may still allocate: ``MemAvailable`` (or ``os.sysconf``'s
    available pages), lowered to the free part of a cgroup limit; ``inf`` if unknown."""
    free = _meminfo_available()
    if free is None:
        try:
            free = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            free = math.inf
    group = _cgroup_free()
    return min(free, group) if group is not None else free


def format_bytes(b: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= size:
            return f"{b / size:.3g} {unit}"
    return f"{b / 1e3:.3g} kB"


def max_trials(n: int, steps: int, free: float, *, record: bool = False,
               sparse: bool = False) -> int:
    """Largest batch of ``n``-UAV trials whose estimated peak fits in ``free`` bytes."""
    one = run_cost(1, n, steps, record=record, sparse=sparse)
    per_trial = one.peak_bytes - BASE_BYTES
    return max(int((free - BASE_BYTES) // per_trial), 0)


def max_n(batch: int, steps: int, free: float, *, record: bool = False,
          sparse: bool = False) -> int:
    """Largest ``n`` whose batch of ``batch`` trials fits in ``free`` bytes (0: none)."""
    def fits(n: int) -> bool:
        return run_cost(batch, n, steps, record=record, sparse=sparse).peak_bytes <= free

    if not fits(1):
        return 0
    lo, hi = 1, 2
    while fits(hi) and hi < 2 ** 62:
        lo, hi = hi, 2 * hi
    while hi - lo > 1:  # fits(lo), not fits(hi): the cost grows with n
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return lo


def check_run(batch: int, n: int, steps: int, *, record: bool = False, force: bool = False,
              trials_option: str = "trials", n_option: str = "n",
              free: float | None = None, sparse: bool = False,
              steps_option: str | None = None) -> RunCost:
    """Refuse a run that would not fit or (without ``force``) would run too long
    (``sparse``: the executor's sparse pair path, :data:`SPARSE_NEIGHBOURS`).

    Raises
    ------
    ValueError
        One line: the estimate, the machine's free memory and the largest batch that fits
        (memory); or the estimated pair-steps against :data:`MAX_PAIR_STEPS` and what fits
        (work, lifted by ``force``).
    """
    cost = run_cost(batch, n, steps, record=record, sparse=sparse)
    free = available_bytes() if free is None else free
    if cost.peak_bytes > free:
        fit = max_trials(n, steps, free, record=record, sparse=sparse)
        most_n = 0 if fit >= 1 else max_n(batch, steps, free, record=record, sparse=sparse)
        advice = (f"at most {trials_option} {fit}, or simulate in chunks of trials"
                  if fit >= 1 else f"at most {n_option} {most_n} at {trials_option} {batch}"
                  if most_n >= 1 else "not even one UAV fits")
        advice += ", or drop the recording" if record and fit < 1 else ""
        raise ValueError(
            f"{trials_option} {batch} at {n_option} {n} needs ~{format_bytes(cost.peak_bytes)} "
            f"(model: 100 MB + 160 B x trials x n x "
            + ("min(n, 1000) partners" if sparse else "n") + ""
            + (" + the trajectory" if record else "") + f"); this machine has "
            f"{format_bytes(free)} free: {advice}")
    if not force and cost.steps > MAX_STEPS:
        where = f"{steps_option}: " if steps_option else ""
        raise ValueError(f"{where}the run has {cost.steps} steps, over the cap of {MAX_STEPS} "
                         "(shorten the horizon or raise dt; --force runs it anyway)")
    if cost.pair_steps > DAY_PAIR_STEPS:
        fit = int(DAY_PAIR_STEPS // (cost.pair_steps / batch))
        raise ValueError(
            f"{trials_option} {batch} at {n_option} {n} over {steps} steps is "
            f"~{cost.pair_steps:.2g} UAV-pair-steps, over a day even at "
            f"{PAIR_STEPS_PER_S:.0e} pair-steps/s (--force lifts only the {MAX_PAIR_STEPS:.0e} "
            "cap): " + (f"at most {trials_option} {fit} here" if fit >= 1 else
                        f"not one trial: a smaller {n_option.removesuffix(' =')} or fewer "
                        "steps"))
    if not force and cost.pair_steps > MAX_PAIR_STEPS:
        fit = int(MAX_PAIR_STEPS // (max(n * n, n) * max(steps, 1)))
        raise ValueError(
            f"{trials_option} {batch} at {n_option} {n} over {steps} steps is "
            f"~{cost.pair_steps:.2g} UAV-pair-steps, over the cap of {MAX_PAIR_STEPS:.0e} "
            f"(~30-80 min at 2e6-6e6 pair-steps/s): at most {trials_option} {max(fit, 0)} "
            "here, or give --force")
    return cost


def check_work(pair_steps: float, *, force: bool, what: str, advice: str,
               linear_in: tuple[str, int] | None = None) -> None:
    """Refuse (without ``force``) a job of more than :data:`MAX_PAIR_STEPS` UAV-pair-steps
    in all: one line, ``what`` (naming the options) and ``advice``; with ``linear_in``
    ``(option, value)``, an option the work is proportional to, the line also names the
    largest value that fits."""
    def largest(cap: float) -> str:
        if linear_in is None:
            return ""
        option, value = linear_in
        most = int(value * (cap / pair_steps))
        while most >= 1 and most * (pair_steps / value) > cap:  # rounding, never over
            most -= 1
        return (f"; at most {option} {most}" if most >= 1 else
                f"; not even {option} 1 fits")

    if pair_steps > DAY_PAIR_STEPS:  # --force too
        raise ValueError(f"{what} is ~{pair_steps:.2g} UAV-pair-steps, over a day even at "
                         f"{PAIR_STEPS_PER_S:.0e} pair-steps/s (--force lifts only the "
                         f"{MAX_PAIR_STEPS:.0e} cap): {advice}{largest(DAY_PAIR_STEPS)}")
    if not force and pair_steps > MAX_PAIR_STEPS:
        raise ValueError(f"{what} is ~{pair_steps:.2g} UAV-pair-steps, over the cap of "
                         f"{MAX_PAIR_STEPS:.0e}: {advice}{largest(MAX_PAIR_STEPS)}, or give "
                         "--force")


def check_layout_size(n: int, methods, *, force: bool = False, option: str = "--n") -> None:
    """Refuse (without ``force``) a layout size the planner would take too long for:
    ``n > MAX_NLP_N[method]`` for ``compact``/``capture``, ``n > MAX_LAYOUT_N`` for any
    method; and, even with ``force``, an ``n`` whose ``n x n`` assignment problem does not
    fit in memory."""
    n = checks.count("n", n)
    names = [getattr(m, "value", m) for m in methods]
    need = 100e6 + 64.0 * n * n  # a few n x n float64 matrices (assignment, bounds)
    free = available_bytes()
    if need > free:
        raise ValueError(f"{option} {n} needs ~{format_bytes(need)} for its n x n assignment "
                         f"problems; this machine has {format_bytes(free)} free: at most "
                         f"{option} {int(math.sqrt(max(free - 100e6, 0) / 64))}")
    for m in names:
        if m in MAX_NLP_N and nlp_seconds(n, m) > DAY_S:
            raise ValueError(f"{option} {n}: one {m} search is estimated at "
                             f"~{nlp_seconds(n, m) / 3600:.3g} h, over a day even at the "
                             f"fastest measured rate (--force lifts only the cap at n = "
                             f"{MAX_NLP_N[m]}): at most {option} {nlp_day_n(m)}")
    if force:
        return
    over = [m for m in names if m in MAX_NLP_N and n > MAX_NLP_N[m]]
    if over:
        caps = ", ".join(f"{m} at n = {MAX_NLP_N[m]}" for m in over)
        raise ValueError(f"{option} {n}: the NLP layouts are capped ({caps}; beyond that one "
                         "search takes minutes): give a smaller n, other methods, or --force")
    if n > MAX_LAYOUT_N:
        raise ValueError(f"{option} {n} is over the planner's cap of {MAX_LAYOUT_N} "
                         "(layouts, bounds and n x n assignments): give a smaller n or --force")


def nlp_seconds(n: int, method: str) -> float:
    """Estimated seconds [s] of one default ``compact`` or ``capture`` search at ``n`` slots
    (:data:`NLP_SECONDS_AT_CAP`, :data:`NLP_GROWTH`): a lower estimate, for the day guard."""
    return NLP_SECONDS_AT_CAP[method] * (n / MAX_NLP_N[method]) ** NLP_GROWTH


def nlp_day_n(method: str) -> int:
    """Largest ``n`` whose estimated search (:func:`nlp_seconds`) takes at most a day."""
    n = int(MAX_NLP_N[method] * (DAY_S / NLP_SECONDS_AT_CAP[method]) ** (1.0 / NLP_GROWTH))
    while nlp_seconds(n + 1, method) <= DAY_S:  # the float root may land one short or over
        n += 1
    while nlp_seconds(n, method) > DAY_S:
        n -= 1
    return n


def check_nlp_total(sizes: dict, *, what: str) -> None:
    """Refuse, even with ``--force``, layout searches (``{method: [n, ...]}``, methods by name
    or ``Method``; those without an NLP cost nothing here) estimated at more than a day in
    all (:func:`nlp_seconds`); ``what`` names the options."""
    names = {getattr(m, "value", m): ns for m, ns in sizes.items()}
    total = sum(nlp_seconds(n, m) for m, ns in names.items() if m in MAX_NLP_N for n in ns)
    if total > DAY_S:
        raise ValueError(f"{what}: the searches are estimated at ~{total / 3600:.3g} h in all, "
                         "over a day even at the fastest measured rate: give fewer or smaller "
                         "sizes")

"""Global sensitivity of the barrier to the hybrid's gains, the vehicle limits and the
engagement (issue 12 item 2): Sobol indices (Saltelli sampling) or Morris screening, with
SALib.

Inputs (ranges in a TOML file, default ``scenarios/sensitivity.toml``; :data:`PARAMETERS`):
the hybrid's gains ``k_att`` (k_a), ``k_rep`` (k_r), ``omega`` and ``eta`` (its PSO inertia
and field weights; ``beta_max`` optional), ``sensing_radius`` (R_sense), ``v_max``,
``a_max``, ``threat_speed``, ``start_box_scale`` (a factor on every edge of the start box,
its x-y centre and floor kept, as :meth:`Scenario.scaled` grows it) and ``sigma`` (the
crossing point's spread, docs/model.md §8.4).

Outputs, per sample and law (:data:`LAWS`: the online hybrid in the two-phase deployment, and
planned flight of the hex layout), each the mean over the sample's ``T`` trials:

- ``coverage_at_arrival_pct`` — coverage by the UAVs deployed by ``t_arrive``
  (:mod:`analysis.metrics`);
- ``time_to_full_barrier_s`` — when the last UAV hovered; a trial whose barrier is not
  complete within the horizon ``H`` ("never") counts as ``H`` and is flagged: the column
  ``never_full`` holds the fraction of such trials (a right-censored output, stated as such);
- ``violations`` — separation-violation onsets over the run (both laws fly behind the
  certified safety filter, so this is 0 unless a start pair is closer than ``d_safe``);
- ``min_pair_distance_m`` — the closest any two UAVs came during the run (the margin the
  violation count thresholds);
- ``capture_prob`` — probability that the Gaussian crossing point ``Normal(T1, sigma^2 I)``
  falls in the disks deployed by ``t_arrive`` (exact, docs/model.md §8.4), with the sample's
  ``sigma``.

Design choices that make it deterministic and cheap:

- *Common random numbers.* Every sample flies the same ``T`` trials, the streams
  ``trial_rngs(seed, n, T)``: an evaluation is a deterministic function of the seed and its
  sample's values, so the indices are those of the ``T``-trial mean and the start positions'
  noise is not attributed to any parameter. The design (SALib's scrambled Sobol' / Morris
  sampler) is seeded with ``seed`` too.
- *One flight per distinct flight.* ``sigma`` and ``threat_speed`` do not enter a flight (the
  executor reads the threat only through the default horizon, and the horizon here is fixed),
  and planned flight reads no hybrid gain and no ``R_sense``; rows of a chunk that differ
  only there share one simulated flight (:func:`flight_inputs`; a test checks the premise).
- *Batched trials.* The ``T`` trials of a flight are one vectorised :func:`run`.
- *Resumable chunks.* Rows are evaluated in chunks (whole Saltelli blocks or Morris
  trajectories), each stored as a Parquet part under ``DIR/parts/`` with a header (config
  digest, row range, checksum of the decoded columns, as :mod:`analysis.experiment.store`);
  a rerun loads the sound parts and computes only the missing ones.

CLI::

    python -m analysis.sensitivity --samples 1024 --out DIR [--method sobol|morris]
        [--ranges FILE.toml] [--n 10] [--trials-per-sample 8] [--seed 0] [--horizon S]
        [--scheduler local|tcp://HOST:PORT] [--dask-workers K] [--quick]

writes ``DIR/samples.parquet`` (inputs and outputs per sample), ``DIR/indices.csv`` (tidy:
``law, output, parameter, index, value, conf``), ``DIR/indices.json`` and
``DIR/sensitivity.png``, and prints the three most influential parameters per output (by
``ST``, Morris: ``mu_star``) with their 95 % confidence intervals.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable

import numpy as np

from planner.cli import (Parser, UsageError, add_scenario_option, nonnegative_int,
                         output_path, positive_float, positive_int, run_main, scenario_from)
from planner.model.scenario import Scenario

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["PARAMETERS", "ALIASES", "LAWS", "OUTPUTS", "METHODS", "DEFAULT_RANGES",
           "StudyConfig", "Study", "load_ranges", "check_ranges", "apply_sample",
           "flight_inputs", "sample_design", "design", "evaluate_rows", "analyze", "sobol_indices",
           "morris_indices", "top_parameters", "plot_indices", "run_study", "main"]

log = logging.getLogger(__name__)

#: Parameter name -> (what it sets, description). ``fields``: :class:`FieldParams` of the
#: hybrid; ``law``: :class:`HybridLaw`; ``scenario``: a :class:`Scenario` field; ``box``:
#: factor on the start box's edges; ``capture``: the crossing point's spread.
PARAMETERS = {
    "k_att": ("fields", "attraction gain k_a of the hybrid [paper units]"),
    "k_rep": ("fields", "repulsion gain k_r of the hybrid [paper units]"),
    "omega": ("law", "inertia weight of the hybrid's PSO update [-]"),
    "eta": ("law", "field weight of the hybrid's PSO update [-]"),
    "beta_max": ("law", "escape-force magnitude of the hybrid [force units]"),
    "sensing_radius": ("scenario", "R_sense, range of the fields [m]"),
    "v_max": ("scenario", "speed clamp [m/s]"),
    "a_max": ("scenario", "acceleration clamp [m/s^2]"),
    "threat_speed": ("scenario", "threat speed v_threat [m/s]"),
    "start_box_scale": ("box", "factor on every edge of the start box [-]"),
    "sigma": ("capture", "spread of the threat's crossing point on the plane [m]"),
}
#: Names of the paper and the issue accepted for the code's names.
ALIASES = {"k_a": "k_att", "k_r": "k_rep", "R_sense": "sensing_radius",
           "v_threat": "threat_speed"}
#: Laws of the study: the online hybrid (two-phase deployment) and planned flight of the hex
#: layout (CAPT assignment, tracking law behind the safety filter).
LAWS = ("hybrid", "planned-hex")
#: Outputs per law (columns ``"<law>.<output>"`` of samples.parquet).
OUTPUTS = ("coverage_at_arrival_pct", "time_to_full_barrier_s", "violations",
           "min_pair_distance_m", "capture_prob")
#: Flag stored beside the outputs (fraction of trials with no full barrier within H).
NEVER_COLUMN = "never_full"
METHODS = ("sobol", "morris")
DEFAULT_RANGES = Path(__file__).resolve().parents[1] / "scenarios" / "sensitivity.toml"

#: Parameters no flight reads (they enter the outputs only): sigma the capture probability,
#: threat_speed the arrival time at which coverage and capture are taken.
_POST_FLIGHT = frozenset({"sigma", "threat_speed"})
#: Bump when the evaluation or the part format changes (stored parts then recompute).
_FORMAT_VERSION = 1
_META_KEY = b"swarmbarrier-sensitivity"
_TIME_SLACK_S = 1e-9  # as analysis.metrics: a hover step this close to t_arrive counts


# ------------------------------------------------------------------------------ ranges
def _canonical(name: str, source: str) -> str:
    name = ALIASES.get(name, name)
    if name not in PARAMETERS:
        raise ValueError(f"{source}: unknown parameter {name!r} (known: "
                         f"{', '.join(PARAMETERS)}; aliases {', '.join(ALIASES)})")
    return name


def check_ranges(ranges, *, source: str = "ranges") -> dict[str, tuple[float, float]]:
    """``{name: (low, high)}`` with canonical names, in :data:`PARAMETERS` order.

    Raises ``ValueError`` naming the parameter: unknown name, a name given twice (directly
    and by alias), not two finite numbers, ``low >= high``; or no parameter at all.
    """
    if not isinstance(ranges, dict):
        raise ValueError(f"{source}: ranges must map parameter names to [low, high]")
    out: dict[str, tuple[float, float]] = {}
    for raw, value in ranges.items():
        name = _canonical(str(raw), source)
        if name in out:
            raise ValueError(f"{source}: parameter {name!r} given twice (by name and alias)")
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") \
                or len(value) != 2:
            raise ValueError(f"{source}: parameter {name!r} must be [low, high], got {value!r}")
        try:
            low, high = (float(v) for v in value)
        except (TypeError, ValueError):
            raise ValueError(f"{source}: parameter {name!r} must be two numbers [low, high], "
                             f"got {value!r}") from None
        if isinstance(value[0], bool) or isinstance(value[1], bool) \
                or not (math.isfinite(low) and math.isfinite(high)):
            raise ValueError(f"{source}: parameter {name!r} must be two finite numbers, got "
                             f"{value!r}")
        if low >= high:
            raise ValueError(f"{source}: parameter {name!r}: low {low:g} must be below high "
                             f"{high:g}")
        out[name] = (low, high)
    if not out:
        raise ValueError(f"{source}: no parameter to vary")
    return {k: out[k] for k in PARAMETERS if k in out}


def load_ranges(path=None) -> dict[str, tuple[float, float]]:
    """Ranges from a TOML file (top-level ``name = [low, high]`` keys or a ``[ranges]``
    table); default :data:`DEFAULT_RANGES`. Errors are one line naming the file and key."""
    import tomllib

    path = Path(DEFAULT_RANGES if path is None else path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read ranges file {str(path)!r}: {exc.strerror}") from None
    try:
        doc = tomllib.loads(text.decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a valid TOML file ({exc})") from None
    if set(doc) == {"ranges"} and isinstance(doc["ranges"], dict):
        doc = doc["ranges"]
    return check_ranges(doc, source=str(path))


# ---------------------------------------------------------------------------- a sample
def _scaled_box(sc: Scenario, f: float) -> dict:
    lo, hi = np.asarray(sc.start_low), np.asarray(sc.start_high)
    centre, edge = 0.5 * (lo + hi), (hi - lo) * f
    return dict(start_low=(float(centre[0] - 0.5 * edge[0]), float(centre[1] - 0.5 * edge[1]),
                           float(lo[2])),
                start_high=(float(centre[0] + 0.5 * edge[0]),
                            float(centre[1] + 0.5 * edge[1]), float(lo[2] + edge[2])))


def apply_sample(values: dict, scenario: Scenario | None = None, law=None):
    """The scenario, hybrid law and ``sigma`` of one sample.

    Parameters
    ----------
    values : dict — parameter name -> value (canonical names); missing ones keep the base's
    scenario : Scenario, default the paper's
    law : HybridLaw, default ``HybridLaw()``

    Returns ``(scenario, law, sigma)``; a value the scenario or law refuses is a
    ``ValueError`` naming the parameter.
    """
    from planner.executor.laws import HybridLaw
    from planner.model import checks

    sc = Scenario() if scenario is None else scenario
    law = HybridLaw() if law is None else law
    sc_changes, law_changes, field_changes = {}, {}, {}
    sigma = 5.0
    for name, v in values.items():
        kind = PARAMETERS[_canonical(name, "sample")][0]
        if kind == "scenario":
            sc_changes[name] = float(v)
        elif kind == "law":
            law_changes[name] = float(v)
        elif kind == "fields":
            field_changes[name] = float(v)
        elif kind == "box":
            f = checks.positive(name, float(v))
            sc_changes.update(_scaled_box(sc, f))
        else:
            sigma = float(v)
    try:
        if sc_changes:
            sc = sc.replace(**sc_changes)
        if law_changes:
            law = dataclasses.replace(law, **law_changes)
        if field_changes:
            law = law.with_fields(**field_changes)
        sigma = checks.sigma("sigma", sigma, sc.safety_radius)
    except ValueError as exc:
        raise ValueError(f"{_culprit(values, scenario, law)}{exc}") from None
    return sc, law, sigma


def _culprit(values: dict, scenario, law) -> str:
    """``"parameter = value: "`` of the first parameter that alone is refused, else ``""``."""
    if len(values) < 2:
        return "".join(f"{k} = {v:g}: " for k, v in values.items())
    for k, v in values.items():
        try:
            apply_sample({k: v}, scenario, law)
        except ValueError:
            return f"{k} = {v:g}: "
    return "with " + ", ".join(f"{k} = {v:g}" for k, v in values.items()) + ": "


def flight_inputs(law: str, names: Iterable[str]) -> list[str]:
    """The parameters among ``names`` that the flight of ``law`` reads: not ``sigma`` nor
    ``threat_speed`` (outputs only), and for planned flight none of the hybrid's gains and
    not ``sensing_radius`` (the tracking law, the limiter and the hex layout read neither)."""
    if law not in LAWS:
        raise ValueError(f"law must be one of {', '.join(LAWS)}, got {law!r}")
    out = [n for n in names if n not in _POST_FLIGHT]
    if law == "planned-hex":
        out = [n for n in out if PARAMETERS[n][0] not in ("law", "fields")
               and n != "sensing_radius"]
    return out


# ------------------------------------------------------------------------------ config
@dataclass(frozen=True)
class StudyConfig:
    """Everything a study's numbers depend on.

    Attributes
    ----------
    ranges : dict — parameter -> (low, high) (:func:`check_ranges`)
    method : ``"sobol"`` (Saltelli sampling, ``samples (D + 2)`` evaluations) or
        ``"morris"`` (``samples`` trajectories, ``samples (D + 1)`` evaluations)
    samples : int — base samples N (Sobol: a power of two) or Morris trajectories
    n : int — UAVs per trial
    trials : int — trials per sample (common to every sample)
    seed : int — seeds the design, the trials and the bootstrap of the intervals
    horizon_s : float or None — simulated time H; default the latest ``t_arrive`` of the
        design (so coverage at arrival is defined for every sample); a flight runs to
        ``max(H, t_arrive)`` and the time to full barrier is censored at ``H``
    scenario : Scenario — base values of the parameters not varied (the paper's)
    chunk : int — Saltelli blocks (Sobol) or trajectories (Morris) per stored part
    num_levels : int — Morris grid levels
    resamples : int — bootstrap resamples of the confidence intervals (95 %)
    """

    ranges: dict
    method: str = "sobol"
    samples: int = 64
    n: int = 10
    trials: int = 8
    seed: int = 0
    horizon_s: float | None = None
    scenario: Scenario = field(default_factory=Scenario)
    chunk: int = 8
    num_levels: int = 4
    resamples: int = 200

    def __post_init__(self) -> None:
        from planner.model import checks

        object.__setattr__(self, "ranges", check_ranges(self.ranges))
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got "
                             f"{self.method!r}")
        checks.count("samples", self.samples, minimum=2)
        if self.method == "sobol" and self.samples & (self.samples - 1):
            raise ValueError(f"samples must be a power of two for Sobol' sampling (its "
                             f"balance properties), got {self.samples}")
        # two UAVs at least: the closest-pair output needs a pair
        checks.count("n", self.n, minimum=2)
        checks.count("trials", self.trials)
        checks.seed("seed", self.seed)
        if self.horizon_s is not None:
            checks.positive("horizon_s", self.horizon_s)
        if not isinstance(self.scenario, Scenario):
            raise ValueError(f"scenario must be a Scenario, got "
                             f"{type(self.scenario).__name__}")
        checks.count("chunk", self.chunk)
        checks.count("num_levels", self.num_levels, minimum=2)
        checks.count("resamples", self.resamples, minimum=10)

    @property
    def names(self) -> list[str]:
        return list(self.ranges)

    @property
    def problem(self) -> dict:
        """SALib's problem definition."""
        return {"num_vars": len(self.ranges), "names": self.names,
                "bounds": [list(b) for b in self.ranges.values()]}

    @property
    def block(self) -> int:
        """Rows per base sample (Sobol, ``D + 2``) or trajectory (Morris, ``D + 1``)."""
        d = len(self.ranges)
        return d + 2 if self.method == "sobol" else d + 1

    @property
    def evaluations(self) -> int:
        return self.samples * self.block

    def digest(self) -> str:
        """Digest of the configuration, the executor version and the laws (part names)."""
        from importlib.metadata import version

        from planner.executor.engine import EXECUTOR_VERSION
        from planner.executor.laws import HybridLaw
        from planner.executor.tracking import TrackingLaw

        doc = {"format": _FORMAT_VERSION, "executor": EXECUTOR_VERSION,
               "salib": version("SALib"), "method": self.method, "samples": self.samples,
               "ranges": self.ranges, "n": self.n, "trials": self.trials, "seed": self.seed,
               "horizon_s": self.horizon_s, "scenario": self.scenario.fields_dict(),
               "chunk": self.chunk, "num_levels": self.num_levels,
               "laws": [repr(HybridLaw()), repr(TrackingLaw())]}
        text = json.dumps(doc, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def to_dict(self) -> dict:
        return {"method": self.method, "samples": self.samples,
                "ranges": {k: list(v) for k, v in self.ranges.items()}, "n": self.n,
                "trials_per_sample": self.trials, "seed": self.seed,
                "horizon_s": self.horizon_s, "chunk": self.chunk,
                "num_levels": self.num_levels, "resamples": self.resamples,
                "evaluations": self.evaluations, "scenario": self.scenario.fields_dict()}


def sample_design(problem: dict, samples: int, *, method: str = "sobol", seed: int = 0,
                  num_levels: int = 4) -> np.ndarray:
    """SALib's sample matrix for ``problem``: the Saltelli scheme of a scrambled Sobol'
    sequence with ``calc_second_order=False`` (``samples (D + 2)`` rows, in blocks ``A,
    AB_1 .. AB_D, B``), or ``samples`` Morris trajectories (``samples (D + 1)`` rows);
    seeded with ``seed``."""
    import warnings

    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy's Sobol' balance note
        if method == "sobol":
            from SALib.sample import sobol

            return sobol.sample(problem, samples, calc_second_order=False, seed=seed)
        from SALib.sample import morris

        return morris.sample(problem, samples, num_levels=num_levels, seed=seed)


def design(cfg: StudyConfig) -> np.ndarray:
    """The study's sample matrix ``(evaluations, D)`` (:func:`sample_design`)."""
    return sample_design(cfg.problem, cfg.samples, method=cfg.method, seed=cfg.seed,
                         num_levels=cfg.num_levels)


def _t_arrive(sc: Scenario, threat_speed: float) -> float:
    return (sc.track_length - sc.intercept_distance) / threat_speed


def _horizon(cfg: StudyConfig, X: np.ndarray) -> float:
    if cfg.horizon_s is not None:
        return float(cfg.horizon_s)
    if "threat_speed" in cfg.ranges:
        return _t_arrive(cfg.scenario, float(X[:, cfg.names.index("threat_speed")].min()))
    return cfg.scenario.t_arrive


def _validate(cfg: StudyConfig, X: np.ndarray) -> None:
    """Every sample's scenario, law and sigma, and the start box of the smallest box scale
    (it must hold ``n`` starts), before any flight (``ValueError`` naming sample and
    parameter)."""
    names = cfg.names
    for i, x in enumerate(X):
        try:
            apply_sample(dict(zip(names, x)), cfg.scenario)
        except ValueError as exc:
            raise ValueError(f"sample {i} of the design: {exc}") from None
    if "start_box_scale" in names:
        from planner.model.rng import trial_rngs

        i = int(np.argmin(X[:, names.index("start_box_scale")]))
        sc, _, _ = apply_sample(dict(zip(names, X[i])), cfg.scenario)
        try:
            for g in trial_rngs(cfg.seed, cfg.n, cfg.trials):
                sc.sample_starts(cfg.n, g)
        except ValueError as exc:
            raise ValueError(f"sample {i} of the design: start_box_scale = "
                             f"{X[i, names.index('start_box_scale')]:g}: {exc}") from None


# -------------------------------------------------------------------------- evaluation
def _fly(law: str, sc: Scenario, hybrid, cfg: StudyConfig, horizon_s: float):
    """One flight of ``cfg.trials`` trials (one vectorised run)."""
    from planner.model.rng import trial_rngs

    rngs = trial_rngs(cfg.seed, cfg.n, cfg.trials)
    if law == "hybrid":
        from planner.executor.engine import run

        return run(sc, cfg.n, rngs, law=hybrid, horizon_s=horizon_s)
    from planner.layouts.base import Method
    from planner.layouts.build import build_layout
    from planner.plan import fly_plan

    layout = build_layout(sc, Method.HEX, cfg.n, seed=cfg.seed)
    return fly_plan(sc, layout.slots_world, rngs, horizon_s=horizon_s, n=cfg.n)[0]


class _FlightOutputs:
    """The outputs of one flight for any ``t_arrive`` and ``sigma`` (the rows that share it):
    what depends on the flight alone is computed once, the disks deployed by each
    ``t_arrive`` once per arrival time. The barrier quantities follow :mod:`analysis.metrics`
    (``time_to_full_barrier_s``, ``coverage_at_arrival_pct``; a test checks they agree)."""

    def __init__(self, result, horizon_s: float) -> None:
        from analysis.metrics import deployed_mask

        sc = result.scenario
        self.r, self.n = sc.safety_radius, result.n
        hovered = result.hover_step >= 0
        self.hover_t = result.hover_step * sc.dt
        full = np.where(hovered.all(axis=1),
                        np.max(np.where(hovered, self.hover_t, -np.inf), axis=1), np.nan)
        never = ~(full <= horizon_s + _TIME_SLACK_S)
        self.fixed = {"time_to_full_barrier_s": float(np.where(never, horizon_s, full).mean()),
                      "violations": float(np.mean(result.violations)),
                      "min_pair_distance_m": float(np.mean(result.min_pair_distance)),
                      NEVER_COLUMN: float(never.mean())}
        self.deployed = deployed_mask(result)
        self.plane = sc.to_plane(result.final_pos)
        self._by_arrival: dict[float, tuple[float, list]] = {}

    def _arrival(self, t_arrive: float) -> tuple[float, list]:
        """Mean coverage at ``t_arrive`` and each trial's centres of the disks deployed by
        then (checked disjoint for the capture probability)."""
        if t_arrive not in self._by_arrival:
            from planner.model.geometry import coverage_pct, union_area

            early = self.deployed & (self.hover_t <= t_arrive + _TIME_SLACK_S)
            area = np.asarray(union_area(np.where(early[..., None], self.plane, np.nan),
                                         self.r), float).reshape(len(early))
            cover = float(np.asarray(coverage_pct(area, self.n, self.r), float).mean())
            centres = [_disjoint(p[e], self.r) for p, e in zip(self.plane, early)]
            self._by_arrival[t_arrive] = cover, centres
        return self._by_arrival[t_arrive]

    def at(self, t_arrive: float, sigma: float) -> dict:
        """The outputs (means over the trials) for one sample's ``t_arrive`` and ``sigma``."""
        from planner.model.geometry import disk_capture_prob

        cover, centres = self._arrival(float(t_arrive))
        capture = [float(np.sum(disk_capture_prob(c, self.r, sigma))) if len(c) else 0.0
                   for c in centres]
        return {"coverage_at_arrival_pct": cover, **self.fixed,
                "capture_prob": float(np.mean(capture))}


def _outputs(result, t_arrive: float, sigma: float, horizon_s: float) -> dict:
    """The outputs of ``result`` for one ``t_arrive`` and ``sigma`` (:class:`_FlightOutputs`)."""
    return _FlightOutputs(result, horizon_s).at(t_arrive, sigma)


#: [m] deployed disks may overlap by this much: the hybrid's first UAV deploys at its
#: trigger point, a few cm from T1, so its neighbours' slots can be ~1 mm closer than 2 R_s
_OVERLAP_TOL_M = 1e-2


def _disjoint(centres: np.ndarray, r: float) -> np.ndarray:
    """``centres`` ``(k, 2)`` of disks whose capture probability is the sum of their exact
    masses (docs/model.md §8.4). Disks overlapping by up to :data:`_OVERLAP_TOL_M` count as
    disjoint: the lens two such disks share has area < 1.9e-3 m^2 (R_s = 2 m), so its mass,
    counted twice, is below ``1.9e-3 / (2 pi sigma^2)`` (7.5e-5 at sigma = 2 m); a larger
    overlap is an error."""
    from planner.model.geometry import min_pair_distance

    if len(centres) >= 2:
        closest = min_pair_distance(centres)
        if closest < 2 * r - _OVERLAP_TOL_M:
            raise ValueError(f"deployed disks overlap by more than {_OVERLAP_TOL_M} m "
                             f"(closest pair {closest:.6g} m apart, 2 R_s = {2 * r:g} m): "
                             "capture probability is exact only for disjoint disks")
    return centres


def evaluate_rows(X: np.ndarray, cfg: StudyConfig, horizon_s: float) -> dict[str, np.ndarray]:
    """Outputs of the rows ``X`` ``(m, D)`` for every law: ``{"<law>.<output>": (m,)}``.

    Rows whose flight inputs (:func:`flight_inputs`) are equal share one flight; it runs to
    ``max(horizon_s, latest t_arrive of its rows)``."""
    names = cfg.names
    X = np.asarray(X, dtype=float)
    out = {f"{law}.{o}": np.full(len(X), np.nan) for law in LAWS
           for o in (*OUTPUTS, NEVER_COLUMN)}
    setups = [apply_sample(dict(zip(names, x)), cfg.scenario) for x in X]
    arrive = np.array([sc.t_arrive for sc, _, _ in setups])
    for law in LAWS:
        cols = [names.index(k) for k in flight_inputs(law, names)]
        groups: dict[tuple, list[int]] = {}
        for i, x in enumerate(X):
            groups.setdefault(tuple(x[cols]), []).append(i)
        for rows in groups.values():
            sc, hybrid, _ = setups[rows[0]]
            res = _fly(law, sc, hybrid, cfg, max(horizon_s, float(arrive[rows].max())))
            flight = _FlightOutputs(res, horizon_s)
            for i in rows:
                got = flight.at(float(arrive[i]), setups[i][2])
                for k, v in got.items():
                    out[f"{law}.{k}"][i] = v
    return out


@dataclass(frozen=True)
class _Task:
    start: int
    stop: int
    X: np.ndarray
    cfg: StudyConfig
    horizon_s: float


def _evaluate_task(task: _Task) -> "pd.DataFrame":
    """One chunk's rows (runs in a worker process)."""
    return _frame(task.start, task.X, task.cfg.names,
                  evaluate_rows(task.X, task.cfg, task.horizon_s))


def _frame(start: int, X: np.ndarray, names, outputs: dict) -> "pd.DataFrame":
    import pandas as pd

    df = pd.DataFrame({"sample": np.arange(start, start + len(X), dtype=np.int64)})
    for j, name in enumerate(names):
        df[name] = np.asarray(X[:, j], dtype=float)
    for k, v in outputs.items():
        df[k] = np.asarray(v, dtype=float)
    return df


def output_columns() -> list[str]:
    return [f"{law}.{o}" for law in LAWS for o in (*OUTPUTS, NEVER_COLUMN)]


# --------------------------------------------------------------------------- part store
def _part_path(parts: Path, start: int, stop: int, key: str) -> Path:
    return parts / f"rows_{start:07d}-{stop:07d}_{key}.parquet"


def _write_part(df: "pd.DataFrame", path: Path, start: int, stop: int, key: str) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from analysis.experiment.store import data_sha256
    from planner.io import atomic_write

    head = json.dumps({"format_version": _FORMAT_VERSION, "digest": key, "start": start,
                       "stop": stop, "columns": list(df.columns),
                       "sha256": data_sha256(df)}, sort_keys=True)
    table = pa.Table.from_pandas(df, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           _META_KEY: head.encode()})
    return atomic_write(path, lambda p: pq.write_table(table, p), suffix=".parquet")


def _load_part(path: Path, start: int, stop: int, key: str, X: np.ndarray,
               names) -> "pd.DataFrame | None":
    """A stored part if its header, checksum, rows and inputs are this chunk's, else None
    (a warning names the file and the reason when a file is there but unusable)."""
    import pandas as pd
    import pyarrow.parquet as pq

    from analysis.experiment.store import data_sha256

    if not path.exists():
        return None
    try:
        meta = pq.read_metadata(path).metadata or {}
        df = pd.read_parquet(path)
        head = json.loads(meta[_META_KEY])
        want = ["sample", *names, *output_columns()]
        reason = None
        if head.get("format_version") != _FORMAT_VERSION or head.get("digest") != key:
            reason = "a part of another configuration"
        elif (head.get("start"), head.get("stop")) != (start, stop):
            reason = "another row range"
        elif list(df.columns) != want or head.get("columns") != want:
            reason = "unexpected columns"
        elif head.get("sha256") != data_sha256(df):
            reason = "checksum mismatch (data changed after it was written)"
        elif not np.array_equal(df["sample"].to_numpy(), np.arange(start, stop)) \
                or not np.array_equal(df[list(names)].to_numpy(float), X):
            reason = "rows are not this chunk's samples"
        elif not np.isfinite(df[output_columns()].to_numpy(float)).all():
            reason = "non-finite outputs"
    except Exception as exc:  # noqa: BLE001 — any unreadable part is recomputed
        reason = f"unreadable ({type(exc).__name__}: {exc})"
    if reason:
        log.warning("recomputing part %s: %s", path, reason)
        return None
    return df


# ----------------------------------------------------------------------------- schedule
def _map_chunks(fn: Callable, tasks: list, *, scheduler=None, workers: int | None = None,
                on_result: Callable) -> None:
    """Call ``on_result(index, fn(tasks[index]))`` in this process for every task, as they
    complete. No scheduler and at most one worker: in this process, in order. Otherwise
    :func:`analysis.experiment.runner.map_chunks` (``scheduler`` ``"local"``: a Dask
    LocalCluster, ``"tcp://HOST:PORT"``: an existing cluster, ``None``: a process pool of
    ``workers``)."""
    if scheduler is None and (workers or 1) == 1:
        for i, task in enumerate(tasks):
            on_result(i, fn(task))
        return
    from analysis.experiment.runner import map_chunks

    map_chunks(fn, tasks, scheduler=scheduler, workers=workers, on_result=on_result)


def _add_scheduler_options(parser) -> None:
    """``--scheduler`` and ``--dask-workers``, as every sweep CLI has them."""
    from analysis.experiment.scheduler import add_scheduler_options

    add_scheduler_options(parser)


def _check_scheduler(value):
    if value is None or not isinstance(value, str):
        return value
    if value == "local" or (value.startswith("tcp://") and len(value) > 6):
        return value
    raise ValueError(f"scheduler must be 'local' or 'tcp://HOST:PORT', got {value!r}")


# ------------------------------------------------------------------------------ indices
def _analysis_seed(seed: int) -> int:
    # SALib's sobol.analyze falls back to the global numpy stream for a falsy seed (0)
    return int(np.random.SeedSequence([int(seed), 12]).generate_state(1)[0]) or 1


def _constant(Y: np.ndarray) -> bool:
    """Whether ``Y`` is constant up to rounding (its spread below 1e-12 of its size), so
    that a variance decomposition means nothing."""
    return bool(np.ptp(Y) <= 1e-12 * max(1.0, float(np.max(np.abs(Y)))))


def sobol_indices(problem: dict, Y, *, resamples: int = 200, seed: int = 0) -> dict:
    """First-order and total Sobol indices with 95 % bootstrap half-widths:
    ``{"S1", "S1_conf", "ST", "ST_conf"}``, each ``(D,)`` (SALib ``sobol.analyze``,
    ``calc_second_order=False``). An output constant over the base samples ``A`` and ``B``
    has no indices (NaN): the estimators divide by its variance there."""
    Y = np.asarray(Y, dtype=float)
    d = problem["num_vars"]
    if not np.isfinite(Y).all():
        raise ValueError("Y holds a non-finite value")
    if Y.size % (d + 2):
        raise ValueError(f"Y holds {Y.size} values, not a multiple of D + 2 = {d + 2} (the "
                         "Saltelli blocks of sample_design)")
    # the estimators divide by the variance over the base samples A and B
    if _constant(np.r_[Y[0::d + 2], Y[d + 1::d + 2]]):
        nan = np.full(d, np.nan)
        return {"S1": nan, "S1_conf": nan, "ST": nan, "ST_conf": nan}
    from SALib.analyze import sobol

    si = sobol.analyze(problem, Y, calc_second_order=False, num_resamples=resamples,
                       conf_level=0.95, seed=_analysis_seed(seed))
    return {k: np.asarray(si[k], dtype=float) for k in ("S1", "S1_conf", "ST", "ST_conf")}


def morris_indices(problem: dict, X, Y, *, num_levels: int = 4, resamples: int = 200,
                   seed: int = 0) -> dict:
    """Morris elementary effects: ``{"mu_star", "mu_star_conf", "sigma", "mu"}``
    (SALib ``morris.analyze``, 95 % bootstrap of ``mu_star``). A constant output: NaN."""
    Y = np.asarray(Y, dtype=float)
    d = problem["num_vars"]
    if not np.isfinite(Y).all():
        raise ValueError("Y holds a non-finite value")
    if _constant(Y):
        nan = np.full(d, np.nan)
        return {"mu_star": nan, "mu_star_conf": nan, "sigma": nan, "mu": nan}
    from SALib.analyze import morris

    si = morris.analyze(problem, np.asarray(X, dtype=float), Y, num_resamples=resamples,
                        conf_level=0.95, num_levels=num_levels, seed=_analysis_seed(seed))
    return {k: np.asarray(si[k], dtype=float) for k in ("mu_star", "mu_star_conf", "sigma",
                                                         "mu")}


def analyze(cfg: StudyConfig, samples: "pd.DataFrame") -> "pd.DataFrame":
    """Tidy indices of every law and output: columns ``law, output, parameter, index,
    value, conf`` (``index`` S1/ST for Sobol, mu_star/sigma/mu for Morris; ``conf`` the 95 %
    half-width, NaN where SALib gives none; NaN values for a constant output)."""
    import pandas as pd

    names = cfg.names
    X = samples[names].to_numpy(float)
    rows = []
    for law in LAWS:
        for out in OUTPUTS:
            Y = samples[f"{law}.{out}"].to_numpy(float)
            if cfg.method == "sobol":
                si = sobol_indices(cfg.problem, Y, resamples=cfg.resamples, seed=cfg.seed)
                pairs = (("S1", "S1_conf"), ("ST", "ST_conf"))
            else:
                si = morris_indices(cfg.problem, X, Y, num_levels=cfg.num_levels,
                                    resamples=cfg.resamples, seed=cfg.seed)
                pairs = (("mu_star", "mu_star_conf"), ("sigma", None), ("mu", None))
            for j, p in enumerate(names):
                for idx, conf in pairs:
                    rows.append({"law": law, "output": out, "parameter": p, "index": idx,
                                 "value": float(si[idx][j]),
                                 "conf": float(si[conf][j]) if conf else np.nan})
    return pd.DataFrame(rows)


def top_parameters(indices: pd.DataFrame, k: int = 3) -> pd.DataFrame:
    """The ``k`` most influential parameters per law and output, by ``ST`` (Morris:
    ``mu_star``), with the value and its 95 % half-width. A parameter whose index is 0 (to
    1e-12: no evaluation pair of the design saw it change the output) is not listed, so an
    output may list fewer than ``k``; outputs constant over the design list none."""
    import pandas as pd

    key = "ST" if (indices["index"] == "ST").any() else "mu_star"
    sub = indices[(indices["index"] == key) & (indices["value"] > 1e-12)]
    rows = []
    for (law, out), g in sub.groupby(["law", "output"], sort=False):
        g = g.sort_values("value", ascending=False, kind="stable").head(k)
        for rank, r in enumerate(g.itertuples(), start=1):
            rows.append({"law": law, "output": out, "rank": rank, "parameter": r.parameter,
                         "index": key, "value": r.value, "conf": r.conf})
    return pd.DataFrame(rows, columns=["law", "output", "rank", "parameter", "index", "value",
                                       "conf"])


def _top_text(indices: pd.DataFrame, k: int = 3) -> str:
    top = top_parameters(indices, k)
    lines = []
    for law in LAWS:
        for out in OUTPUTS:
            g = top[(top["law"] == law) & (top["output"] == out)]
            sub = indices[(indices["law"] == law) & (indices["output"] == out)]
            if sub["value"].isna().all():
                where = "base samples" if (sub["index"] == "ST").any() else "samples"
                lines.append(f"{law:12s} {out:24s} no indices: constant over the design's "
                             f"{where}")
                continue
            items = ", ".join(f"{r.parameter} {r.index} = {r.value:.3f} ± {r.conf:.3f}"
                              for r in g.itertuples())
            rest = ("" if len(g) >= k else ", the rest 0" if len(g) else
                    "ST = 0 for every parameter (no evaluation pair saw it change)")
            lines.append(f"{law:12s} {out:24s} {items}{rest}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------- figure
def plot_indices(indices: "pd.DataFrame", path=None, *, title: str | None = None):
    """Bar chart of the indices with their 95 % intervals: one panel per output (rows) and
    law (columns); S1 and ST (Morris: mu_star) side by side per parameter. Saved to ``path``
    if given; returns the matplotlib figure."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sobol_ = (indices["index"] == "ST").any()
    shown = ("S1", "ST") if sobol_ else ("mu_star",)
    colours = {"S1": "tab:blue", "ST": "tab:orange", "mu_star": "tab:green"}
    params = list(dict.fromkeys(indices["parameter"]))
    fig, axes = plt.subplots(len(OUTPUTS), len(LAWS), figsize=(5.2 * len(LAWS),
                                                                 2.5 * len(OUTPUTS)),
                             sharex=True, squeeze=False)
    x = np.arange(len(params))
    width = 0.8 / len(shown)
    for r, out in enumerate(OUTPUTS):
        for c, law in enumerate(LAWS):
            ax = axes[r, c]
            sub = indices[(indices["law"] == law) & (indices["output"] == out)]
            if sub["value"].isna().all():
                ax.text(0.5, 0.5, "no indices: constant over the base samples", ha="center",
                        va="center", transform=ax.transAxes, color="0.4")
            for k, idx in enumerate(shown):
                s = sub[sub["index"] == idx].set_index("parameter").reindex(params)
                ax.bar(x + (k - (len(shown) - 1) / 2) * width, s["value"], width,
                       yerr=s["conf"], capsize=2, color=colours[idx], label=idx,
                       error_kw={"elinewidth": 0.8})
            ax.axhline(0, color="0.5", lw=0.6)
            ax.set_title(f"{law}: {out}", fontsize=9)
            if c == 0:
                ax.set_ylabel("Sobol index" if sobol_ else "mu*")
            ax.grid(axis="y", alpha=0.3)
    for ax in axes[-1]:
        ax.set_xticks(x, params, rotation=45, ha="right", fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", ncol=len(shown), fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10, x=0.02, ha="left")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    if path is not None:
        from planner.io import atomic_write

        atomic_write(path, lambda p: fig.savefig(p, dpi=120), suffix=Path(path).suffix)
    return fig


# -------------------------------------------------------------------------------- study
@dataclass(frozen=True)
class Study:
    """A finished study: its config, the samples (inputs and outputs per row), the tidy
    indices, and how many chunks were loaded and computed."""

    config: StudyConfig
    samples: "pd.DataFrame"
    indices: "pd.DataFrame"
    horizon_s: float
    chunks_loaded: int
    chunks_computed: int
    wall_s: float

    def top(self, k: int = 3) -> "pd.DataFrame":
        return top_parameters(self.indices, k)

    def figure(self, path=None):
        c = self.config
        return plot_indices(self.indices, path, title=(
            f"{c.method}, N = {c.samples} ({c.evaluations} evaluations), n = {c.n} UAVs, "
            f"{c.trials} trials per sample, H = {self.horizon_s:.1f} s"))

    def to_dict(self) -> dict:
        top = self.top()
        return {"config": self.config.to_dict(), "horizon_s": self.horizon_s,
                "laws": list(LAWS), "outputs": list(OUTPUTS),
                "never_full": {law: float(self.samples[f"{law}.{NEVER_COLUMN}"].mean())
                               for law in LAWS},
                "indices": self.indices.to_dict(orient="records"),
                "top3": top.to_dict(orient="records"),
                "chunks_loaded": self.chunks_loaded, "chunks_computed": self.chunks_computed,
                "wall_s": self.wall_s}


def run_study(cfg: StudyConfig, out_dir=None, *, scheduler=None, workers: int | None = None,
              progress: bool = True, figure: bool = True) -> Study:
    """Sample, evaluate (resumably with ``out_dir``), analyse.

    ``scheduler``: ``None`` (this process; a process pool with ``workers`` > 1),
    ``"local"`` (a Dask LocalCluster of ``workers`` processes, default the CPUs),
    ``"tcp://HOST:PORT"`` (an existing Dask cluster) or a started
    :class:`analysis.experiment.scheduler.Scheduler`; the results do not depend on it.
    With ``out_dir`` every chunk is stored under ``out_dir/parts/`` as it finishes and a
    rerun computes only the missing ones; ``samples.parquet``, ``indices.csv``,
    ``indices.json`` and (with ``figure``) ``sensitivity.png`` are written at the end. Ctrl-C raises
    ``KeyboardInterrupt`` naming the chunks stored.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    scheduler = _check_scheduler(scheduler)
    t0 = time.perf_counter()
    X = design(cfg)
    _validate(cfg, X)
    horizon = _horizon(cfg, X)
    out = Path(out_dir) if out_dir is not None else None
    parts = out / "parts" if out is not None else None
    key = cfg.digest()
    step = cfg.block * cfg.chunk
    spans = [(a, min(a + step, len(X))) for a in range(0, len(X), step)]
    done: dict[int, pd.DataFrame] = {}
    for a, b in spans:
        if parts is not None:
            df = _load_part(_part_path(parts, a, b, key), a, b, key, X[a:b], cfg.names)
            if df is not None:
                done[a] = df
    loaded = len(done)
    tasks = [_Task(a, b, X[a:b], cfg, horizon) for a, b in spans if a not in done]
    bar = tqdm(total=len(X), initial=sum(len(d) for d in done.values()), unit="sample",
               desc="sensitivity", disable=not progress)
    stored = loaded

    def finish(i: int, df) -> None:
        nonlocal stored
        t = tasks[i]
        if parts is not None:
            _write_part(df, _part_path(parts, t.start, t.stop, key), t.start, t.stop, key)
            stored += 1
        done[t.start] = df
        bar.update(t.stop - t.start)

    try:
        _map_chunks(_evaluate_task, tasks, scheduler=scheduler, workers=workers,
                    on_result=finish)
    except KeyboardInterrupt:
        raise KeyboardInterrupt(f"interrupted: {stored} of {len(spans)} chunks stored"
                                + ("; rerun the same command to resume" if parts else "")
                                ) from None
    finally:
        bar.close()
    samples = pd.concat([done[a] for a, _ in spans], ignore_index=True)
    indices = analyze(cfg, samples)
    study = Study(cfg, samples, indices, horizon, loaded, len(tasks),
                  time.perf_counter() - t0)
    if out is not None:
        _write_outputs(study, out, figure=figure)
    return study


def _write_outputs(study: Study, out: Path, *, figure: bool = True) -> list[Path]:
    from analysis.experiment.store import write_parquet
    from planner.io import atomic_write, write_json

    files = [write_parquet(study.samples, out / "samples.parquet"),
             atomic_write(out / "indices.csv",
                          lambda p: study.indices.to_csv(p, index=False), suffix=".csv"),
             write_json(out / "indices.json", study.to_dict())]
    if figure:
        import matplotlib.pyplot as plt

        plt.close(study.figure(out / "sensitivity.png"))
        files.append(out / "sensitivity.png")
    return files


# ----------------------------------------------------------------------------------- CLI
#: The quick (smoke) setting: a few samples, a small swarm, two trials.
QUICK = {"samples": 2, "n": 5, "trials": 2}
#: Defaults of the full setting (sized so 1024 Sobol samples fit ~25 min on 2 cores).
DEFAULTS = {"samples": 64, "n": 10, "trials": 8}


def _parser():
    p = Parser(
        prog="python -m analysis.sensitivity",
        description="Global sensitivity of coverage at arrival, time to full barrier, "
                    "violations and capture probability (online hybrid and planned hex "
                    "flight) to the hybrid's gains, the vehicle limits and the engagement: "
                    "Sobol indices (Saltelli sampling) or Morris screening with SALib.")
    p.add_argument("--samples", type=positive_int, default=None,
                   help=f"base samples N (Sobol: a power of two; N (D + 2) evaluations) or "
                        f"Morris trajectories; default {DEFAULTS['samples']} "
                        f"(--quick {QUICK['samples']})")
    p.add_argument("--method", choices=METHODS, default="sobol", help="index method")
    p.add_argument("--ranges", metavar="FILE.toml", default=None,
                   help="parameter ranges (name = [low, high]); default "
                        "scenarios/sensitivity.toml")
    p.add_argument("--n", type=positive_int, default=None,
                   help=f"UAVs per trial; default {DEFAULTS['n']} (--quick {QUICK['n']})")
    p.add_argument("--trials-per-sample", type=positive_int, default=None,
                   help=f"trials per sample, the same for every sample; default "
                        f"{DEFAULTS['trials']} (--quick {QUICK['trials']})")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="root seed")
    p.add_argument("--horizon", type=positive_float, default=None,
                   help="simulated time H [s]; default the latest t_arrive of the design")
    p.add_argument("--chunk", type=positive_int, default=8,
                   help="base samples (Morris: trajectories) per stored part")
    _add_scheduler_options(p)
    p.add_argument("--quick", action="store_true", help="the quick (smoke) setting")
    add_scenario_option(p)
    p.add_argument("--out", default="results/sensitivity", help="output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    return run_main(_parser(), _main, argv)


def _config(args) -> StudyConfig:
    base = QUICK if args.quick else DEFAULTS
    try:
        ranges = load_ranges(args.ranges)
    except ValueError as exc:
        raise UsageError(f"--ranges: {exc}") from None
    try:
        _check_scheduler(args.scheduler)
    except ValueError as exc:
        raise UsageError(f"--scheduler: {exc}") from None
    if args.dask_workers is not None and args.scheduler != "local":
        raise UsageError("--dask-workers sizes --scheduler local only (a tcp:// cluster has "
                         "the workers it was started with)")
    values = {"samples": args.samples, "n": args.n, "trials": args.trials_per_sample}
    options = {"samples": "--samples", "n": "--n", "trials": "--trials-per-sample"}
    chosen = {k: base[k] if v is None else v for k, v in values.items()}
    try:
        return StudyConfig(ranges=ranges, method=args.method, seed=args.seed,
                           horizon_s=args.horizon, scenario=scenario_from(args),
                           chunk=args.chunk, **chosen)
    except ValueError as exc:
        msg = str(exc)
        for k, opt in options.items():
            if msg.startswith(k + " "):
                raise UsageError(f"{opt}: {msg}") from None
        raise


def _main(args) -> int:
    out = output_path("--out", args.out, directory=True)
    cfg = _config(args)
    study = run_study(cfg, out, scheduler=args.scheduler, workers=args.dask_workers,
                      progress=not args.no_progress)
    never = ", ".join(f"{law} {100 * study.samples[f'{law}.{NEVER_COLUMN}'].mean():.1f} %"
                      for law in LAWS)
    print(f"{cfg.method}: N = {cfg.samples}, D = {len(cfg.ranges)}, {cfg.evaluations} "
          f"evaluations, n = {cfg.n}, {cfg.trials} trials per sample, horizon "
          f"{study.horizon_s:.1f} s ({study.chunks_loaded} chunks loaded, "
          f"{study.chunks_computed} computed)")
    print(f"trials with no full barrier within the horizon (time counted as H): {never}")
    print(f"three most influential parameters per output (95 % intervals):\n"
          f"{_top_text(study.indices)}")
    print(f"wrote {out / 'samples.parquet'}, {out / 'indices.csv'}, {out / 'indices.json'}, "
          f"{out / 'sensitivity.png'}")
    print(f"wall time {study.wall_s:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The study's configuration and its design: what its numbers depend on, its key, and the
sample matrix (SALib's Saltelli scheme or Morris trajectories)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field

import numpy as np

from analysis.sensitivity.params import METHODS, apply_sample, check_ranges
from planner import provenance
from planner.model.scenario import Scenario

__all__ = ["STUDY_SOURCES", "StudyConfig", "sample_design", "design", "horizon_of",
           "validate_design"]

#: The modules whose source the study's numbers depend on: the simulation and the metrics,
#: and this package (the evaluation, the outputs, the part layout).
STUDY_SOURCES = (*provenance.RESULT_SOURCES, "analysis.sensitivity")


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
    smoke : bool — a smoke test (``--quick``): it checks that the pipeline runs; its design
        is far too small for its indices to mean anything, and its outputs say so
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
    smoke: bool = False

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
        if not isinstance(self.smoke, bool):
            raise ValueError(f"smoke must be True or False, got {self.smoke!r}")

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
        """Key of the study's stored parts: the part file format, the source of
        :data:`STUDY_SOURCES`, SALib's version, everything the numbers depend on and the
        laws' defaults. ``smoke`` and ``resamples`` do not enter (they change no stored
        row)."""
        from importlib.metadata import version

        from analysis.experiment.store import FORMAT_VERSION
        from planner.executor.laws import HybridLaw
        from planner.executor.tracking import TrackingLaw

        doc = {"format": FORMAT_VERSION, "source": provenance.source_digest(*STUDY_SOURCES),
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
                "evaluations": self.evaluations, "smoke_test": self.smoke,
                "scenario": self.scenario.fields_dict()}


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


def horizon_of(cfg: StudyConfig, X: np.ndarray) -> float:
    """The simulated time H of the study on design ``X``: ``cfg.horizon_s``, else the
    latest ``t_arrive`` of the design."""
    if cfg.horizon_s is not None:
        return float(cfg.horizon_s)
    if "threat_speed" in cfg.ranges:
        return _t_arrive(cfg.scenario, float(X[:, cfg.names.index("threat_speed")].min()))
    return cfg.scenario.t_arrive


def validate_design(cfg: StudyConfig, X: np.ndarray) -> None:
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

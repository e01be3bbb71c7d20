"""The project's one algorithm registry (docs/model.md §5, §8).

Seven algorithms, every one a motion law flown by :func:`planner.executor.engine.run`:

- the paper's four (paper §3.1.1), flown in its two-phase deployment (assembly at ``T1``,
  then the ready queue hands out polar-grid slots online); the hybrid flies behind the
  certified safety filter, ``hybrid-unfiltered`` is the same law without it;
- two *planned* executions (beyond the paper): the slots of a layout are decided first (the
  ``compact`` NLP packing or the ``hex`` lattice), each UAV is assigned one by minimum sum of
  squared distances, and the tracking law flies the straight-line CAPT reference of that
  assignment behind the safety filter (:mod:`planner.executor.tracking`).

Every CLI, the experiment runner and the tests take algorithms from here by name.
"""

from __future__ import annotations

import enum

__all__ = ["Algorithm", "parse_algorithm", "make_law", "PAPER_ALGORITHMS"]


class Algorithm(enum.Enum):
    """An algorithm of the project, by its command-line name."""

    PURE_APF = "pure-apf"  # classical APF, two-phase (paper §3.1.1)
    PURE_PSO = "pure-pso"  # standard PSO, no repulsion, two-phase
    IPSO = "ipso"  # PSO + extra attraction on the best particle, two-phase
    HYBRID = "hybrid"  # hybrid APF–PSO, two-phase (paper §2), behind the safety filter
    HYBRID_UNFILTERED = "hybrid-unfiltered"  # the same law without the safety filter
    PLANNED_COMPACT = "planned-compact"  # compact NLP layout, assigned, reference tracked
    PLANNED_HEX = "planned-hex"  # hex-lattice layout, assigned, reference tracked

    @property
    def label(self) -> str:
        """Display name (tables and figures)."""
        return _LABELS[self]

    @property
    def planned(self) -> bool:
        """True when the slots are decided before flight."""
        return self in (Algorithm.PLANNED_COMPACT, Algorithm.PLANNED_HEX)

    @property
    def layout_method(self):
        """The :class:`planner.layouts.base.Method` of a planned algorithm, else ``None``."""
        from planner.layouts.base import Method

        return {Algorithm.PLANNED_COMPACT: Method.COMPACT,
                Algorithm.PLANNED_HEX: Method.HEX}.get(self)


_LABELS = {
    Algorithm.PURE_APF: "Pure APF",
    Algorithm.PURE_PSO: "Pure PSO",
    Algorithm.IPSO: "IPSO",
    Algorithm.HYBRID: "Hybrid APF–PSO",
    Algorithm.HYBRID_UNFILTERED: "Hybrid APF–PSO (no filter)",
    Algorithm.PLANNED_COMPACT: "Planned (compact NLP)",
    Algorithm.PLANNED_HEX: "Planned (hex lattice)",
}

#: The paper's four algorithms, in its Table 1 order.
PAPER_ALGORITHMS = (Algorithm.PURE_APF, Algorithm.PURE_PSO, Algorithm.IPSO, Algorithm.HYBRID)


def parse_algorithm(name) -> Algorithm:
    """The :class:`Algorithm` called ``name``; ``ValueError`` listing the names otherwise."""
    from planner.model import checks

    return checks.choice("algorithm", name, Algorithm)


def make_law(algorithm):
    """The motion law of ``algorithm`` (a name or :class:`Algorithm`) with its default
    parameters; a planned algorithm tracks its CAPT reference
    (:class:`planner.executor.tracking.TrackingLaw`)."""
    from baselines.pure_apf import PureAPF
    from baselines.pure_pso import IPSO, PurePSO
    from planner.executor.laws import HybridLaw

    algorithm = parse_algorithm(algorithm)
    if algorithm.planned:  # PLANNED_COMPACT, PLANNED_HEX: track the CAPT reference
        from planner.executor.tracking import TrackingLaw

        return TrackingLaw()
    if algorithm is Algorithm.HYBRID_UNFILTERED:
        return HybridLaw(safety_filter=False)
    factory = {Algorithm.PURE_APF: PureAPF, Algorithm.PURE_PSO: PurePSO,
               Algorithm.IPSO: IPSO}.get(algorithm, HybridLaw)
    return factory()

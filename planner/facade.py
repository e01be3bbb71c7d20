"""The short way in: :func:`plan` a barrier, :func:`fly` it, and judge it with
:func:`analysis.evaluate`::

    from planner import plan, fly
    from analysis import evaluate
    p = plan(20, method="compact", seed=0)
    print(evaluate(fly(p, trials=3)).to_dict()["coverage_pct"]["mean"])

Each call checks its arguments and raises ``ValueError`` naming the bad one. Everything here
is a thin layer over the modules that do the work (:func:`planner.layouts.build.build_layout`,
:func:`planner.plans.make_plan`, :func:`planner.plans.fly_plan`), which stay available for
finer control.
"""

from __future__ import annotations

from os import PathLike

from planner.model.scenario import Scenario

__all__ = ["plan", "fly"]


def _scenario(scenario) -> Scenario:
    if scenario is None:
        return Scenario()
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, PathLike)):
        from planner.model.scenario import load_scenario

        return load_scenario(scenario)
    raise ValueError(f"scenario must be a Scenario, a path to a scenario TOML file or None, "
                     f"got {type(scenario).__name__}")


def plan(n: int, *, method: str = "compact", scenario: Scenario | str | PathLike | None = None,
         seed: int = 0, sigma: float = 5.0, vehicle=None):
    """The barrier plan of ``n`` UAVs: layout, assignment of trial 0's starts, bounds.

    Parameters
    ----------
    n : int — UAVs (and slots)
    method : ``"compact"`` (minimum enclosing radius), ``"capture"`` (maximum capture
        probability), ``"hex"`` or ``"grid"`` (docs/model.md §8)
    scenario : Scenario, path to a scenario TOML file, or ``None`` for the paper's engagement
    seed : int >= 0 — seeds the layout search and the start positions
    sigma : float, m — spread of the threat's crossing point the plan is judged for
    vehicle : VehicleProfile, a built-in's name (``"px4-multicopter"``), a vehicle TOML file,
        or ``None`` for the scenario's (docs/model.md §3.6)

    Returns
    -------
    planner.plans.Plan — save it with ``.save(path)``, reload with ``Plan.load(path)``
    """
    from planner.layouts.build import build_layout
    from planner.plans import make_plan

    sc = _scenario(scenario)
    if vehicle is not None:
        from planner.model.vehicle import vehicle_profile

        sc = sc.replace(vehicle=vehicle_profile(vehicle))
    layout = build_layout(sc, method, n, sigma=sigma, seed=seed)
    return make_plan(sc, layout, sigma=sigma, seed=seed)


def fly(plan, *, trials: int = 1, seed: int | None = None, record: bool = False):
    """Planned flight of ``plan`` over ``trials`` trials (docs/model.md §4).

    Trial ``k`` starts from the positions of trial ``k`` of ``seed`` (default: the plan's own
    seed, so trial 0 starts where the plan's assignment was computed). ``record=True`` keeps
    every position (``RunResult.positions``).

    Returns
    -------
    planner.executor.result.RunResult — pass it to :func:`analysis.evaluate`
    """
    from planner.model import checks
    from planner.model.rng import trial_rngs
    from planner.plans import Plan, fly_plan

    if not isinstance(plan, Plan):
        raise ValueError(f"plan must be a Plan (from planner.plans or Plan.load), got "
                         f"{type(plan).__name__}")
    trials = checks.count("trials", trials)
    seed = plan.seed if seed is None else checks.seed("seed", seed)
    result, _ = fly_plan(plan.scenario, plan.layout.slots_world,
                         trial_rngs(seed, plan.n, trials), record=record)
    return result

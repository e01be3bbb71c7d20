"""A plan file is checked against its own scenario when it is read: every field's type, slots
above the floor and 2 R_s apart, world slots and starts what the scenario and seed give, the
makespan bound recomputed for the plan's scenario; a plan without a scenario is refused. An
untouched plan reads back equal, and the bound a lying plan is refused for is the bound its
scenario really gives (computed here from the scenario independently of the file)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planner.bounds.makespan import rest_makespan_for
from planner.layouts.lattice import hex_layout
from planner.model.scenario import Scenario
from planner.plans import Plan, make_plan

SC = Scenario()


@pytest.fixture(scope="module")
def doc() -> dict:
    return json.loads(json.dumps(make_plan(SC, hex_layout(SC, 4), sigma=5.0, seed=0).to_dict()))


def _edited(doc: dict, edit) -> dict:
    d = json.loads(json.dumps(doc))
    edit(d)
    return json.loads(json.dumps(d))  # Infinity and all, as a file would hold it


def test_an_untouched_plan_reads_back_equal(doc):
    plan = Plan.from_dict(doc)
    assert json.loads(json.dumps(plan.to_dict())) == doc


def _slot_at_altitude(doc: dict, z: float) -> list[float]:
    """Plane coordinates of a point straight below slot 0 at altitude ``z`` (the plane's
    upward in-plane direction, computed here from the scenario's basis)."""
    s0 = np.array(doc["layout"]["slots_plane"][0])
    g = SC.basis[:, 2]  # dz per unit of plane coordinates
    s = s0 - g / (g @ g) * (SC.to_world(s0)[2] - z)
    assert math.isclose(SC.to_world(s)[2], z, abs_tol=1e-9)
    return s.tolist()


@pytest.mark.parametrize("edit,name", [
    (lambda d: d.pop("scenario"), "no 'scenario'"),
    (lambda d: d.update(scenario=None), "'scenario' must be a mapping"),
    (lambda d: d.update(scenario=[]), "'scenario' must be a mapping"),
    (lambda d: d.pop("layout"), "no 'layout'"),
    (lambda d: d.pop("bounds"), "no 'bounds'"),
    (lambda d: d.update(bogus=1), "bogus"),
    (lambda d: d["layout"].update(iterations=[1]), "iterations"),
    (lambda d: d["layout"].update(iterations=math.inf), "iterations"),
    (lambda d: d["layout"].update(iterations=1.5), "iterations"),
    (lambda d: d["layout"].update(iterations=-1), "iterations"),
    (lambda d: d["layout"].update(solve_s={}), "solve_s"),
    (lambda d: d["layout"].update(solve_s=math.inf), "solve_s"),
    (lambda d: d["layout"].update(notes=5), "notes"),
    (lambda d: d["layout"].update(notes=[5]), "notes"),
    (lambda d: d["layout"].update(status=3), "status"),
    (lambda d: d["layout"].update(bogus=3), "bogus"),
    (lambda d: d["layout"].update(slots_plane=[[1e300, 0.0]] * 4), "slots_plane"),
    (lambda d: d["layout"]["slots_world"][0].__setitem__(2, 0.5), "slots_world"),
    (lambda d: d["assignment"].__setitem__(0, 0.0), "assignment"),
    (lambda d: d["starts"][0].__setitem__(0, d["starts"][0][0] + 1.0), "starts"),
    (lambda d: d.update(seed=1), "starts"),
    (lambda d: d["bounds"].update(makespan_min_s=1.0), "makespan_min_s"),
    (lambda d: d["bounds"].update(makespan_method="sparse"), "makespan_min_s"),
    (lambda d: d["scenario"].update(a_max=3.0), "makespan_min_s"),
])
def test_a_plan_that_lies_is_refused_by_name(doc, edit, name):
    with pytest.raises(ValueError) as info:
        Plan.from_dict(_edited(doc, edit), source="p.json")
    message = str(info.value)
    assert name in message and "\n" not in message, message


def test_a_slot_below_the_floor_is_refused(doc):
    def below(d):
        d["layout"]["slots_plane"][0] = _slot_at_altitude(d, 0.5)
        d["layout"].pop("slots_world")
    with pytest.raises(ValueError, match="slot 0 is at altitude 0.5 m, below min_altitude"):
        Plan.from_dict(_edited(doc, below))


def test_the_refused_makespan_is_what_the_edited_scenario_gives(doc):
    """a_max = 3 instead of 10: the saved 10 m/s^2 bound is refused, and the message names
    the bound of the edited scenario, recomputed here; saved with that bound the plan reads."""
    edited = _edited(doc, lambda d: d["scenario"].update(a_max=3.0))
    sc = Scenario(a_max=3.0)
    want = rest_makespan_for(sc, np.array(doc["starts"]),
                             sc.to_world(np.array(doc["layout"]["slots_plane"])))
    assert want.time_s > doc["bounds"]["makespan_min_s"]  # slower vehicles: a later barrier
    with pytest.raises(ValueError, match=f"{want.time_s:g} s"):
        Plan.from_dict(edited)
    edited["bounds"]["makespan_min_s"] = want.time_s
    assert Plan.from_dict(edited).makespan_bound_s == want.time_s


@pytest.mark.parametrize("edit,name", [
    (lambda d: d.pop("scenario"), "scenario"),
    (lambda d: d["layout"].update(iterations=math.inf), "iterations"),
    (lambda d: d["layout"].update(notes=5), "notes"),
    (lambda d: d["scenario"].update(a_max=3.0), "makespan_min_s"),
    (lambda d: d["scenario"].update(t_arrive=5.0), "t_arrive"),
])
def test_simulate_refuses_a_lying_plan_in_one_line(doc, edit, name, tmp_path, capsys):
    from planner import simulate

    path = tmp_path / "plan.json"
    path.write_text(json.dumps(_edited(doc, edit)))
    assert simulate.main(["--plan", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and name in err[0], err
    assert str(path) in err[0]

"""``simulate --plan mission.json``: ``--trials`` is refused in one line (a saved mission has
no draw of its own: every trial would be the same flight), and the HTML view labels every
UAV by the mission phase of each frame, read back from the written page."""

from __future__ import annotations

import json

import pytest


@pytest.fixture(scope="module")
def mission_file(tmp_path_factory):
    from planner.solve import main

    path = tmp_path_factory.mktemp("mission") / "m.json"
    assert main(["--n", "6", "--method", "hex", "--launch", "grid", "--save-plan",
                 str(path)]) == 0
    return path


@pytest.mark.parametrize("trials", ["1", "3"])
def test_trials_with_a_mission_is_one_error_line(mission_file, trials, capsys, tmp_path):
    from planner.simulate import main

    out = tmp_path / "r.json"
    assert main(["--plan", str(mission_file), "--trials", trials, "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --trials")
    assert "same flight" in err[0]
    assert not out.exists()


def test_trials_default_still_fifty_without_a_mission(capsys):
    from planner.simulate import main

    assert main(["--n", "2", "--algorithm", "planned-hex", "--horizon", "0.5", "--force",
                 "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["trials"] == 50


def _frames(page_text: str) -> list:
    """The animation frames plotly wrote into the page (``Plotly.addFrames(id, [...])``)."""
    key = "Plotly.addFrames("
    at = page_text.index(key) + len(key)
    at = page_text.index(",", at) + 1  # past the div id
    frames, _ = json.JSONDecoder().raw_decode(page_text[at:].lstrip())
    return frames


def test_mission_page_labels_every_frame_by_its_phase(mission_file, tmp_path, capsys):
    from planner.simulate import main

    page, out = tmp_path / "m.html", tmp_path / "m.json"
    assert main(["--plan", str(mission_file), "--html", str(page), "--json", str(out)]) == 0
    capsys.readouterr()
    phases = json.loads(out.read_text())["mission"]["flown"]["phases"]
    frames = _frames(page.read_text(encoding="utf-8"))
    assert len(frames) > 20
    seen = set()
    for frame in frames:
        t = float(frame["name"])
        uavs = frame["data"][0]
        labels = {text.split("<br>")[1] for text in uavs["hovertext"]}
        assert len(labels) == 1, labels  # one phase for the whole swarm at a time
        label = labels.pop()
        assert label.startswith("phase: ") and "hovering" not in label
        name = label.removeprefix("phase: ")
        # the frame's time lies in that phase (frame names are rounded to 0.1 s)
        inside = [p["phase"] for p in phases
                  if p["start_s"] - 0.051 <= t <= p["end_s"] + 0.051]
        assert name in inside, (t, name, inside)
        seen.add(name)
    assert {"takeoff", "transit", "return", "landing"} <= seen
    last = frames[-1]["data"][0]["hovertext"][0]
    assert "phase: landing" in last  # the page ends on the landing, not "hovering"


def test_the_plain_view_keeps_its_status_labels():
    from planner.export.html import run_figure
    from planner.model.scenario import Scenario
    from planner.simulate import simulate

    result, _ = simulate(Scenario(), "planned-hex", 4, 1, 0, record=True)
    fig = run_figure(result, max_frames=10)
    texts = fig.frames[-1].data[0].hovertext
    assert all("status: hovering" in t for t in texts)
    with pytest.raises(ValueError, match="phases"):
        run_figure(result, max_frames=10, phases=[("cruise", 0, 5)])

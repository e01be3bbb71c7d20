import math

import numpy as np
import pytest

from planner.model.scenario import Scenario


def test_paper_geometry():
    s = Scenario()
    # docs/model.md §1: |P_start| = 1711.72 m, t_arrive = 50.39 s, 504 steps of 0.1 s
    assert s.track_length == pytest.approx(1711.72, abs=0.01)
    assert s.t_arrive == pytest.approx(50.39, abs=0.01)
    assert s.arrive_steps == 504
    assert np.linalg.norm(s.t1) == pytest.approx(200.0)
    # T1 lies on the track, 200 m from the asset toward the threat
    assert np.allclose(s.t1 / 200.0, np.array(s.p_start) / s.track_length)


def test_basis_orthonormal_and_right_handed():
    s = Scenario()
    m = np.stack([s.u_x, s.u_y, s.normal])
    assert np.allclose(m @ m.T, np.eye(3), atol=1e-12)
    assert np.allclose(np.cross(s.normal, s.u_x), s.u_y)
    assert abs(s.u_x[2]) < 1e-12  # u_x horizontal (n x e_z)


def test_vertical_track_uses_ex():
    s = Scenario(p_start=(0, 0, 1000), p_end=(0, 0, 0))
    m = np.stack([s.u_x, s.u_y, s.normal])
    assert np.allclose(m @ m.T, np.eye(3), atol=1e-12)


def test_threat_reaches_t1_at_t_arrive():
    s = Scenario()
    assert np.allclose(s.threat_position(s.t_arrive), s.t1, atol=1e-9)
    assert s.plane_offset(s.threat_position(0.0)) < 0  # starts on the far side


def test_plane_roundtrip():
    s = Scenario()
    rng = np.random.default_rng(1)
    ab = rng.normal(size=(20, 2)) * 10
    assert np.allclose(s.to_plane(s.to_world(ab)), ab)
    assert np.allclose(s.plane_offset(s.to_world(ab)), 0, atol=1e-9)


def test_dict_roundtrip():
    s = Scenario(safety_radius=1.5)
    assert Scenario.from_dict(s.to_dict()) == s


@pytest.mark.parametrize("field,value", [
    ("safety_radius", -1.0), ("safety_radius", 0.0), ("dt", 0.0), ("dt", -0.1),
    ("sensing_radius", math.nan), ("v_max", math.inf), ("threat_speed", 0),
    ("intercept_distance", 5000.0), ("p_start", (0, 0, 0)), ("p_start", (math.nan, 0, 0)),
    ("min_altitude", -1.0), ("a_max", -2),
])
def test_bad_values_name_the_field(field, value):
    with pytest.raises(ValueError) as e:
        Scenario(**{field: value})
    msg = str(e.value)
    assert field in msg or ("p_start" in msg and field == "p_start") or "d_i" in msg


@pytest.mark.parametrize("field,value", [
    ("v_max", "15"), ("threat_speed", True), ("dt", None), ("safety_radius", [2.0]),
    ("a_max", "ten"), ("p_start", "1600,600,100"),
])
def test_wrong_types_are_rejected_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        Scenario(**{field: value})


def test_a_max_alone_changes_a_scenario():
    # no field is derived from a_max and frozen, so replace() sees the new limit everywhere
    slow = Scenario().replace(a_max=3.0)
    assert slow.a_max == 3.0 and slow == Scenario(a_max=3.0)
    with pytest.raises(ValueError, match="ground_brake"):  # the old ground guard's field
        Scenario(ground_brake=2.0)


def test_from_dict_rejects_unknown_keys():
    with pytest.raises(ValueError, match="unknown scenario key 'foo'"):
        Scenario.from_dict({"foo": 1})


def test_toml_file_sets_fields(tmp_path):
    from planner.model.scenario import load_scenario

    path = tmp_path / "sc.toml"
    path.write_text("sensing_radius = 5.0\np_start = [1000.0, 0.0, 50.0]\n")
    sc = load_scenario(path)
    assert sc == Scenario(sensing_radius=5.0, p_start=(1000.0, 0.0, 50.0))
    # a [scenario] table is read the same way
    path.write_text("[scenario]\nsensing_radius = 5.0\np_start = [1000.0, 0.0, 50.0]\n")
    assert load_scenario(path) == sc


@pytest.mark.parametrize("text,words", [
    ("foo = 1\n", ["unknown scenario key", "foo"]),
    ("v_max = 'fast'\n", ["v_max"]),
    ("v_max = -1.0\n", ["v_max"]),
    ("v_max = \n", ["not a valid scenario file"]),
    ("p_start = [1.0, 2.0]\n", ["p_start", "3-vector"]),
])
def test_bad_toml_names_file_and_key(tmp_path, text, words):
    from planner.model.scenario import load_scenario

    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as e:
        load_scenario(path)
    for w in words:
        assert w in str(e.value)
    assert str(path) in str(e.value)

"""The straight-line CAPT reference of a planned flight (planner/executor/reference.py)."""

import numpy as np
import pytest

from planner.assign import min_sum_squares_assignment
from planner.bounds.rest import rest_to_rest_distance
from planner.executor.reference import (ACCEL_FRACTION, SPEED_FRACTION, Reference,
                                        straight_line_reference)
from planner.layouts.lattice import hex_layout
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario

SC = Scenario()


def _instance(n, trials, seed):
    """Scenario starts of ``trials`` trials and their sum-of-squares goals on the hex layout."""
    slots = hex_layout(SC, n).slots_world
    starts = np.stack([SC.sample_starts(n, g) for g in trial_rngs(seed, n, trials)])
    goals = np.stack([slots[min_sum_squares_assignment(s, slots)] for s in starts])
    return starts, goals


def _grid_states(ref: Reference, extra: int = 3):
    """Reference positions and velocities at every step ``k = 0 .. K + extra``."""
    ks = range(int(ref.steps.max()) + extra + 1)
    states = [ref.state(k * ref.dt) for k in ks]
    return np.stack([p for p, _ in states]), np.stack([v for _, v in states])


@pytest.mark.parametrize("n,seed", [(5, 0), (12, 1), (30, 2)])
def test_reference_within_fractions_of_the_limits(n, seed):
    starts, goals = _instance(n, 4, seed)
    ref = straight_line_reference(SC, starts, goals)
    pos, vel = _grid_states(ref)
    speed = np.linalg.norm(vel, axis=-1)
    assert speed.max() <= SPEED_FRACTION * SC.v_max * (1 + 1e-9)
    dv = np.linalg.norm(np.diff(vel, axis=0), axis=-1)
    assert dv.max() <= ACCEL_FRACTION * SC.a_max * SC.dt * (1 + 1e-9)
    # discrete-time consistent: each step moves by its velocity times dt, as the executor does
    np.testing.assert_allclose(np.diff(pos, axis=0), vel[1:] * SC.dt, atol=1e-9)
    # the longest line of each trial actually uses the cruise speed (it is not needlessly slow)
    longest = np.linalg.norm(goals - starts, axis=-1).max(axis=1)
    assert np.all(speed.max(axis=(0, 2)) >= 0.95 * SPEED_FRACTION * SC.v_max)
    assert np.all(longest > 100.0)


def test_reference_starts_and_ends_at_rest():
    starts, goals = _instance(10, 5, 3)
    ref = straight_line_reference(SC, starts, goals)
    p0, v0 = ref.state(0.0)
    np.testing.assert_array_equal(p0, starts)
    assert not np.any(v0)
    for b in range(ref.batch):
        t_end = ref.duration_s[b]
        p, v = ref.state(t_end)
        np.testing.assert_allclose(p[b], goals[b], atol=1e-9)
        # the last step is slow enough to be shed in one step ...
        assert np.linalg.norm(v[b], axis=-1).max() <= ACCEL_FRACTION * SC.a_max * SC.dt + 1e-9
        # ... and after it the reference rests on the goals
        for late in (t_end + SC.dt, t_end + 7.3, 1e4):
            p, v = ref.state(late)
            np.testing.assert_allclose(p[b], goals[b], atol=1e-9)
            assert not np.any(v[b])


def test_reference_duration_is_the_discrete_trapezoid_of_the_longest_line():
    """Independent check against planner.bounds.rest: ``K`` is the least step count whose
    rest-to-rest reach under the reference's limits covers the longest line."""
    starts, goals = _instance(15, 6, 4)
    ref = straight_line_reference(SC, starts, goals)
    longest = np.linalg.norm(goals - starts, axis=-1).max(axis=1)
    lim = dict(dt=SC.dt, v_max=SPEED_FRACTION * SC.v_max, a_max=ACCEL_FRACTION * SC.a_max)
    reach = rest_to_rest_distance(ref.steps, **lim)
    before = rest_to_rest_distance(ref.steps - 1, **lim)
    assert np.all(reach >= longest * (1 - 1e-9))
    assert np.all(before < longest)
    np.testing.assert_allclose(ref.duration_s, ref.steps * SC.dt)


def test_reference_between_steps_is_linear():
    starts, goals = _instance(5, 2, 5)
    ref = straight_line_reference(SC, starts, goals)
    k = 17
    a, _ = ref.state(k * SC.dt)
    b, vb = ref.state((k + 1) * SC.dt)
    mid, vmid = ref.state((k + 0.25) * SC.dt)
    np.testing.assert_allclose(mid, 0.75 * a + 0.25 * b, atol=1e-12)
    np.testing.assert_allclose(vmid, vb)  # the velocity of the step in progress


def _capt_pair_bound(starts, goals):
    """CAPT: with ``a . b >= 0`` the pair distance along the lines is at least
    ``A B / sqrt(A^2 + B^2)`` (min over beta of ``(1 - beta)^2 A^2 + beta^2 B^2``)."""
    A = np.linalg.norm(starts[:, :, None] - starts[:, None], axis=-1)
    B = np.linalg.norm(goals[:, :, None] - goals[:, None], axis=-1)
    return A * B / np.sqrt(A**2 + B**2 + 1e-300), A, B


@pytest.mark.parametrize("seed", range(6))
def test_capt_separation_along_the_reference(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 40))
    starts, goals = _instance(n, 3, 100 + seed)
    ref = straight_line_reference(SC, starts, goals)
    pos, _ = _grid_states(ref, extra=0)
    # plus every instant between steps: the pair offset is linear in beta, so sample beta finely
    betas = np.linspace(0.0, 1.0, 401)
    dense = starts[None] + betas[:, None, None, None] * (goals - starts)[None]
    bound, A, B = _capt_pair_bound(starts, goals)
    off = ~np.eye(n, dtype=bool)
    for traj in (pos, dense):
        d = np.linalg.norm(traj[:, :, :, None] - traj[:, :, None], axis=-1).min(axis=0)
        assert np.all(d[:, off] >= bound[:, off] * (1 - 1e-9))
        delta = np.minimum(A[:, off].min(axis=1), B[:, off].min(axis=1))
        assert np.all(d[:, off].min(axis=1) >= delta / np.sqrt(2) * (1 - 1e-9))


def test_capt_separation_random_points():
    """The property needs only the sum-of-squares assignment, not the scenario's geometry."""
    rng = np.random.default_rng(11)
    for _ in range(20):
        n = int(rng.integers(2, 12))
        s = rng.uniform(-20, 20, size=(n, 3))
        g = rng.uniform(-20, 20, size=(n, 3))
        g = g[min_sum_squares_assignment(s, g)]
        ref = straight_line_reference(SC, s, g)
        pos, _ = _grid_states(ref, extra=0)
        bound, _, _ = _capt_pair_bound(s[None], g[None])
        d = np.linalg.norm(pos[:, 0, :, None] - pos[:, 0, None], axis=-1).min(axis=0)
        off = ~np.eye(n, dtype=bool)
        assert np.all(d[off] >= bound[0][off] * (1 - 1e-9))


def test_reference_of_zero_lines_is_at_rest_at_once():
    p = np.zeros((1, 2, 3)) + [[[0, 0, 10], [5, 0, 10]]]
    ref = straight_line_reference(SC, p, p)
    assert ref.steps.tolist() == [0]
    pos, vel = ref.state(0.3)
    np.testing.assert_array_equal(pos, p)
    assert not np.any(vel)


@pytest.mark.parametrize("kwargs,match", [
    (dict(speed_fraction=0.0), "speed_fraction"),
    (dict(speed_fraction=1.5), "speed_fraction"),
    (dict(accel_fraction=-0.1), "accel_fraction"),
])
def test_reference_rejects_bad_fractions(kwargs, match):
    s = np.zeros((1, 2, 3))
    with pytest.raises(ValueError, match=match):
        straight_line_reference(SC, s, s + 1.0, **kwargs)


def test_reference_rejects_bad_shapes_and_times():
    with pytest.raises(ValueError, match="starts and goals"):
        straight_line_reference(SC, np.zeros((1, 2, 3)), np.zeros((1, 3, 3)))
    ref = straight_line_reference(SC, np.zeros((2, 3)), np.ones((2, 3)))
    for bad in (-0.1, np.nan):
        with pytest.raises(ValueError, match="t must be"):
            ref.state(bad)

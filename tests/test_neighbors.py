"""The Verlet pair lists of planner/executor/neighbors.py against brute force.

A :class:`PairCache` keeps each trial's candidate pairs within ``cutoff + margin`` of its last
build and rebuilds a trial only once a UAV moved more than ``margin / 2`` since; every query
of a step must still return exactly the pairs a brute-force computation on the current
positions gives, whatever the motion since the build.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.executor import engine, neighbors
from planner.executor.neighbors import Neighbourhood, PairCache, verlet_margin
from planner.model.rng import trial_rngs
from planner.model.scenario import Scenario

SLACK = 1e-9


def _dist(pos):
    return np.linalg.norm(pos[:, :, None, :] - pos[:, None, :, :], axis=-1)


def _brute_directed(pos, radius, static):
    d = _dist(pos)
    n = pos.shape[1]
    near = (d <= radius * (1 + SLACK) + SLACK) & ~np.eye(n, dtype=bool)
    near &= ~static[:, :, None]  # receivers that stand still are not listed
    return set(zip(*map(list, np.nonzero(near))))


def _brute_unique(pos, radius, static):
    d = _dist(pos)
    n = pos.shape[1]
    iu = np.triu(np.ones((n, n), dtype=bool), 1)
    near = (d <= radius * (1 + SLACK) + SLACK) & iu
    near &= ~(static[:, :, None] & static[:, None, :])  # pairs of two static UAVs left out
    return set(zip(*map(list, np.nonzero(near))))


def _as_set(b, i, j, *, unordered=False):
    if unordered:
        i, j = np.minimum(i, j), np.maximum(i, j)
    out = list(zip(b.tolist(), i.tolist(), j.tolist()))
    assert len(out) == len(set(out)), "a pair listed twice"
    return set(out)


def _is_sorted(b, i, j, n):
    key = (b * n + i) * n + j
    return bool(np.all(np.diff(key) > 0))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lists_hold_every_pair_after_arbitrary_motion(seed):
    """Random walks, some steps below and some above margin / 2 in total since the last
    build, some UAVs static: every query equals brute force at the current positions, and
    a trial is rebuilt exactly when a UAV moved more than margin / 2 since its build."""
    rng = np.random.default_rng(seed)
    batch, n, cutoff, margin = 2, 50, 12.0, 4.0
    pos = rng.uniform(0.0, 40.0, (batch, n, 3))
    static = np.zeros((batch, n), dtype=bool)
    static[:, :8] = True  # the first eight hold still throughout
    cache = PairCache(batch, n, cutoff=cutoff, margin=margin)
    ref = pos.copy()
    for step in range(40):
        scale = 0.4 if step % 7 else 3.0  # now and then a jump beyond margin / 2 at once
        move = rng.normal(0.0, scale, pos.shape)
        move[static] = 0.0
        pos = pos + move
        before = cache.builds.copy()
        hood = cache.at(pos, static=static)
        moved = np.linalg.norm(pos - ref, axis=-1).max(axis=1)
        expect = moved > margin / 2 - 2e-6
        rebuilt = cache.builds > before
        sure = np.abs(moved - margin / 2) > 1e-5  # away from the rounding allowance
        assert np.array_equal(rebuilt[sure], expect[sure]), step
        ref[rebuilt] = pos[rebuilt]
        for r in (cutoff, 0.5 * cutoff, 2.0):
            got = hood.directed_pairs(r)
            assert _is_sorted(*got, n)
            assert _as_set(*got) == _brute_directed(pos, r, static), (step, r)
            u = hood.unique_pairs(r)
            assert _as_set(*u, unordered=True) == _brute_unique(pos, r, static), (step, r)
        # per-trial radii, and a receiver mask
        radius = np.array([cutoff, 5.0])
        recv = rng.random((batch, n)) < 0.5
        b, i, j = hood.directed_pairs(radius, receivers=recv)
        want = {p for p in _brute_directed(pos, cutoff, static)
                if np.linalg.norm(pos[p[0], p[1]] - pos[p[0], p[2]]) <= radius[p[0]] + 1e-8
                and recv[p[0], p[1]]}
        assert _as_set(b, i, j) == want, step
    assert 1 < cache.builds.min() and cache.builds.max() < 40  # rebuilt, but not every step


def test_no_motion_no_rebuild_and_one_trial_alone():
    rng = np.random.default_rng(4)
    pos = rng.uniform(0.0, 30.0, (3, 20, 3))
    cache = PairCache(3, 20, cutoff=10.0, margin=2.0)
    for _ in range(10):
        cache.at(pos)
    assert cache.builds.tolist() == [1, 1, 1] and cache.updates == 10
    moved = pos.copy()
    moved[1, 5, 0] += 1.0 + 1e-3  # one UAV of trial 1 just beyond margin / 2
    cache.at(moved)
    assert cache.builds.tolist() == [1, 2, 1]
    moved[1, 5, 0] += 0.9  # 0.9 since the rebuild: within margin / 2
    cache.at(moved)
    assert cache.builds.tolist() == [1, 2, 1]
    assert cache.rebuild_rate == pytest.approx(4 / 36)


def test_radius_beyond_the_list_rebuilds_that_trial():
    rng = np.random.default_rng(5)
    pos = rng.uniform(0.0, 60.0, (2, 40, 3))
    static = np.zeros((2, 40), dtype=bool)
    cache = PairCache(2, 40, cutoff=5.0, margin=1.0)
    hood = cache.at(pos)
    got = hood.unique_pairs(np.array([5.0, 30.0]))  # trial 1 asks beyond its list
    assert cache.builds.tolist() == [1, 2]
    want = {p for p in _brute_unique(pos, 30.0, static)
            if p[0] == 1 or np.linalg.norm(pos[0, p[1]] - pos[0, p[2]]) <= 5.0 + 1e-8}
    assert _as_set(*got, unordered=True) == want


def test_static_uav_that_moves_again_rebuilds():
    rng = np.random.default_rng(6)
    pos = rng.uniform(0.0, 10.0, (1, 12, 3))
    static = np.ones((1, 12), dtype=bool)
    cache = PairCache(1, 12, cutoff=20.0, margin=2.0)
    hood = cache.at(pos, static=static)
    assert len(hood.directed_pairs(20.0)[0]) == 0  # all static: no pair listed
    static[0, 3] = False
    hood = cache.at(pos, static=static)
    assert cache.builds.tolist() == [2]
    assert _as_set(*hood.directed_pairs(20.0)) == _brute_directed(pos, 20.0, static)


def test_ball_pairs_from_lists_and_from_the_tree():
    """Balls inside the covered radius come from the lists, larger ones from the last tree;
    both must equal brute force at the current positions (motion since the build)."""
    rng = np.random.default_rng(7)
    batch, n = 2, 60
    pos = rng.uniform(0.0, 50.0, (batch, n, 3))
    cache = PairCache(batch, n, cutoff=8.0, margin=3.0)
    cache.at(pos)
    pos = pos + rng.uniform(-0.7, 0.7, pos.shape)  # within margin / 2: no rebuild
    hood = cache.at(pos)
    assert cache.builds.tolist() == [1, 1]
    centres = pos + rng.normal(0.0, 2.0, pos.shape)
    radii = np.where(rng.random((batch, n)) < 0.5, rng.uniform(0.5, 3.0, (batch, n)),
                     rng.uniform(8.0, 25.0, (batch, n)))  # half inside, half beyond
    recv = rng.random((batch, n)) < 0.8
    b, i, j = hood.ball_pairs(centres, radii, recv)
    assert _is_sorted(b, i, j, n)
    dc = np.linalg.norm(pos[:, None, :, :] - centres[:, :, None, :], axis=-1)
    want = (dc <= radii[..., None] * (1 + SLACK) + SLACK) & recv[..., None]
    want &= ~np.eye(n, dtype=bool)
    assert _as_set(b, i, j) == set(zip(*map(list, np.nonzero(want))))


def test_nearest_is_exact_even_beyond_the_lists():
    rng = np.random.default_rng(8)
    pos = rng.uniform(0.0, 20.0, (2, 30, 3))
    pos[1, 7] = (500.0, 500.0, 500.0)  # far beyond every list
    cache = PairCache(2, 30, cutoff=3.0, margin=1.0)
    hood = cache.at(pos)
    d = _dist(pos) + np.where(np.eye(30, dtype=bool), np.inf, 0.0)
    assert np.array_equal(hood.nearest(), np.argmin(d, axis=-1))
    assert np.allclose(hood.nearest_distance(), d.min(axis=-1), rtol=0, atol=1e-12)
    one = Neighbourhood(pos)  # a one-off neighbourhood, as at a run's start
    assert np.array_equal(one.nearest(), np.argmin(d, axis=-1))


def test_no_pair_lists_for_fewer_than_two():
    cache = PairCache(2, 1, cutoff=5.0, margin=1.0)
    hood = cache.at(np.zeros((2, 1, 3)))
    assert len(hood.directed_pairs(5.0)[0]) == 0
    assert np.array_equal(hood.nearest(), np.zeros((2, 1), dtype=int))


@pytest.mark.parametrize("kw,name", [(dict(cutoff=-1.0, margin=1.0), "cutoff"),
                                     (dict(cutoff=1.0, margin=-0.5), "margin"),
                                     (dict(cutoff=float("nan"), margin=1.0), "cutoff")])
def test_bad_cache_parameters(kw, name):
    with pytest.raises(ValueError, match=name):
        PairCache(1, 5, **kw)


def test_bad_positions_shape():
    cache = PairCache(1, 5, cutoff=1.0, margin=1.0)
    with pytest.raises(ValueError, match="pos must have shape"):
        cache.at(np.zeros((1, 6, 3)))


def test_margin_does_not_change_a_run(monkeypatch):
    """The step's pairs are cut from the lists by the current positions in the canonical
    order, so a run is bit-identical whatever the margin (0: rebuilt every step)."""
    n = 150
    sc = Scenario.scaled(n)
    out = []
    for steps in (0.0, 0.5, 3.0):
        monkeypatch.setattr(engine, "verlet_margin",
                            lambda s, k=steps: neighbors.verlet_margin(s, k))
        out.append(engine.run(sc, n, trial_rngs(1, n, 1), horizon_s=6.0, pairs="sparse"))
    for other in out[1:]:
        assert np.array_equal(out[0].final_pos, other.final_pos)
        assert np.array_equal(out[0].filter_brakes, other.filter_brakes)
        assert np.array_equal(out[0].min_pair_distance, other.min_pair_distance)


def test_verlet_margin():
    sc = Scenario()
    assert verlet_margin(sc, 2.0) == pytest.approx(2 * 2.0 * sc.v_max * sc.dt)
    with pytest.raises(ValueError, match="steps"):
        verlet_margin(sc, -1.0)

"""Broadcasts: delay in steps, seeded message loss, each robot's own view."""

import numpy as np

from fpfm_cli.sim.comms import Broadcasts


def _positions(k):
    return np.array([[k, 0.0], [k, 1.0], [k, 2.0]])


def test_no_delay_delivers_immediately():
    b = Broadcasts(_positions(0), delay=0, drop=0.0, rng=np.random.default_rng(0))
    assert np.array_equal(b.exchange(_positions(1))[0, 2], [1.0, 2.0])


def test_no_delay_every_robot_sees_every_position_and_old_views_stay():
    b = Broadcasts(_positions(0)[None], delay=0, drop=0.0, rng=[np.random.default_rng(0)])
    first = b.exchange(_positions(1)[None])
    second = b.exchange(_positions(2)[None])
    assert np.array_equal(second[0], np.broadcast_to(_positions(2), (3, 3, 2)))
    assert np.array_equal(first[0], np.broadcast_to(_positions(1), (3, 3, 2)))


def test_delay_of_three_steps():
    b = Broadcasts(_positions(0), delay=3, drop=0.0, rng=np.random.default_rng(0))
    seen = [b.exchange(_positions(k))[0, 1, 0] for k in range(1, 8)]
    assert seen == [0, 0, 0, 1, 2, 3, 4]  # start positions until the first message arrives


def test_own_position_is_always_current():
    b = Broadcasts(_positions(0), delay=5, drop=0.5, rng=np.random.default_rng(0))
    view = b.exchange(_positions(7))
    assert np.array_equal(view[np.arange(3), np.arange(3)], _positions(7))


def test_drops_are_seeded_and_about_the_stated_rate():
    def run(seed):
        b = Broadcasts(_positions(0), delay=0, drop=0.3, rng=np.random.default_rng(seed))
        return np.array([b.exchange(_positions(k))[:, :, 0].copy() for k in range(1, 2001)])

    a, b = run(1), run(1)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, run(2))
    fresh = a[:, 0, 1] == np.arange(1, 2001)
    assert 0.66 < fresh.mean() < 0.74

import numpy as np
import pytest

from robot_ipp.planners.replay import PrioritizedReplay, SumTree


def test_sum_tree_totals_and_find():
    t = SumTree(5)
    t.update(np.arange(5), np.array([1.0, 2.0, 3.0, 4.0, 0.0]))
    assert t.total == 10.0
    assert t.find(np.array([0.5, 1.5, 2.9, 3.1, 6.5, 9.99])).tolist() == [0, 1, 1, 2, 3, 3]
    t.update(np.array([1, 1]), np.array([5.0, 7.0]))  # repeated index: the last value wins
    assert t.total == 15.0


def test_proportional_sampling_and_weights():
    buf = PrioritizedReplay(8, 4, alpha=1.0, eps=0.0)
    for i in range(4):
        buf.add([0, i], 1, i, float(i), False)
    buf.update_priorities(np.arange(4), np.array([1.0, 2.0, 3.0, 4.0]))
    rng = np.random.default_rng(0)
    counts = np.zeros(4)
    for _ in range(500):
        b = buf.sample(20, beta=1.0, rng=rng)
        counts += np.bincount(b.slot, minlength=4)
    assert counts / counts.sum() == pytest.approx([0.1, 0.2, 0.3, 0.4], abs=0.01)
    b = buf.sample(4, beta=1.0, rng=rng)
    p = np.array([0.1, 0.2, 0.3, 0.4])[b.slot]
    w = 1 / (4 * p)
    assert b.weight == pytest.approx(w / w.max())
    assert b.seq.shape == (4, 2) and b.action.tolist() == b.slot.tolist()


def test_ring_buffer_and_state_round_trip():
    buf = PrioritizedReplay(3, 5)
    for i in range(5):
        buf.add(list(range(i + 1)), i + 1, i, 0.1 * i, i % 2 == 0)
    assert len(buf) == 3 and buf.pos == 2
    assert buf.action.tolist() == [3, 4, 2]
    copy = PrioritizedReplay.from_state_dict(buf.state_dict())
    for key in ("seq", "s_len", "action", "reward", "done"):
        assert np.array_equal(getattr(copy, key), getattr(buf, key))
    assert copy.tree.total == pytest.approx(buf.tree.total)
    r1, r2 = np.random.default_rng(1), np.random.default_rng(1)
    assert np.array_equal(copy.sample(2, 0.5, r1).slot, buf.sample(2, 0.5, r2).slot)

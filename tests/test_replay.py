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


def test_priorities_are_td_error_plus_eps_to_the_alpha_and_new_ones_the_highest():
    """Schaul et al.'s proportional variant: p_i = (|delta_i| + eps)^alpha in the tree; a new
    transition enters at the highest priority seen so far (so it is replayed soon)."""
    buf = PrioritizedReplay(8, 4, alpha=0.6, eps=0.01)
    for i in range(3):
        buf.add([0, i], 1, i, 0.0, False)
    assert buf.tree.tree[buf.tree.size : buf.tree.size + 3].tolist() == [1.0, 1.0, 1.0]  # max priority 1 to start
    td = np.array([0.5, -3.0, 0.0])
    buf.update_priorities(np.arange(3), td)
    leaves = buf.tree.tree[buf.tree.size : buf.tree.size + 3]
    assert leaves == pytest.approx((np.abs(td) + 0.01) ** 0.6, rel=1e-12)
    assert buf.max_priority == pytest.approx(3.01)
    buf.add([0, 3], 1, 3, 0.0, False)
    assert buf.tree.tree[buf.tree.size + 3] == pytest.approx(3.01**0.6, rel=1e-12)
    assert buf.tree.total == pytest.approx(leaves.sum() + 3.01**0.6, rel=1e-12)


def test_sampling_is_stratified():
    """A batch draws one transition from each of ``batch`` equal slices of the priority mass: with
    equal priorities and a batch of the buffer's size, every transition exactly once."""
    buf = PrioritizedReplay(16, 4)
    for i in range(8):
        buf.add([0, i], 1, i, 0.0, False)
    rng = np.random.default_rng(5)
    for _ in range(20):
        assert sorted(buf.sample(8, 0.4, rng).slot.tolist()) == list(range(8))


def test_a_subset_of_a_wrapped_ring_keeps_the_newest_in_order():
    """subset (init_replay's transfer of a base run's buffer): oldest first from the ring's
    position, so the newest ``capacity`` transitions are kept, newest last."""
    buf = PrioritizedReplay(4, 3)
    for i in range(6):  # actions 0..5; the ring holds 4, 5, 2, 3 with pos 2
        buf.add([0, 1], 1, i, float(i), False)
    assert buf.action.tolist() == [4, 5, 2, 3] and buf.pos == 2
    sub = buf.subset(np.ones(4, dtype=bool), 3, 3)
    assert sub.action[: len(sub)].tolist() == [3, 4, 5] and sub.reward[: len(sub)].tolist() == [3.0, 4.0, 5.0]
    assert len(sub) == 3 and sub.pos == 0

"""Prioritised experience replay (Schaul et al. 2016, proportional variant) over IPP transitions.

A transition (s, a, R, s'', done) of the path MDP is stored compactly: the vertex ids of the path
up to the bootstrap state s'' (n steps on, or the episode's end), |s| and |s''|. Q(s) and Q(s'')
are then read off one LSTM pass over the stored sequence, at positions |s| - 1 and |s''| - 1.
With n = 1, s'' = s' = s + [a] (or s itself after an invalid action, which ends the episode).
Each transition also keeps its configuration's v_t and B, which a conditioned Q-network (one
policy trained across many configurations) reads as input; a single-configuration one ignores them.

Sampling probability P(i) = p_i^alpha / sum_j p_j^alpha with p_i = |TD error| + eps; importance
weights w_i = (N P(i))^-beta / max_j w_j, beta annealed to 1 by the caller. A sum tree keeps sampling
and updates O(log N), vectorised over the batch.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Batch(NamedTuple):
    """A sampled mini-batch. seq: (B, L) vertex ids padded with -1; s_len: (B,) |s|; boot: (B,) |s''|;
    action: (B,); reward: (B,) n-step return [nats]; done: (B,) bool; weight: (B,) IS weights; slot: (B,) slots;
    end: (B,) v_t and budget: (B,) B [m] of each transition's configuration."""

    seq: np.ndarray
    s_len: np.ndarray
    boot: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    weight: np.ndarray
    slot: np.ndarray
    end: np.ndarray
    budget: np.ndarray


class SumTree:
    """Binary sum tree over ``capacity`` leaves (capacity rounded up to a power of two)."""

    def __init__(self, capacity: int):
        self.size = 1 << max(1, int(np.ceil(np.log2(max(capacity, 2)))))
        self.tree = np.zeros(2 * self.size)

    @property
    def total(self) -> float:
        return float(self.tree[1])

    def update(self, idx: np.ndarray, value: np.ndarray) -> None:
        """Set leaves idx to value and refresh their ancestors (idx may repeat: last wins).

        Repeated ancestors are recomputed more than once with the same sum, which is harmless
        and cheaper than de-duplicating at every level.
        """
        node = np.asarray(idx, dtype=np.int64) + self.size
        tree = self.tree
        tree[node] = value
        node = node // 2
        while node[0] >= 1:
            tree[node] = tree[2 * node] + tree[2 * node + 1]
            node = node // 2

    def find(self, mass: np.ndarray) -> np.ndarray:
        """Leaf index holding each cumulative mass (vectorised descent)."""
        node = np.ones(len(mass), dtype=np.int64)
        mass = np.asarray(mass, dtype=np.float64).copy()
        while node[0] < self.size:
            left = 2 * node
            go_right = mass > self.tree[left]
            mass = np.where(go_right, mass - self.tree[left], mass)
            node = np.where(go_right, left + 1, left)
        return node - self.size


class PrioritizedReplay:
    """Fixed-capacity ring buffer of IPP transitions with proportional prioritisation."""

    def __init__(self, capacity: int, max_len: int, alpha: float = 0.6, eps: float = 1e-3):
        self.capacity = int(capacity)
        self.max_len = int(max_len)
        self.alpha = alpha
        self.eps = eps
        self.seq = np.full((capacity, max_len), -1, dtype=np.int16)
        self.s_len = np.zeros(capacity, dtype=np.int16)
        self.boot = np.zeros(capacity, dtype=np.int16)
        self.action = np.zeros(capacity, dtype=np.int16)
        self.reward = np.zeros(capacity, dtype=np.float64)
        self.done = np.zeros(capacity, dtype=bool)
        self.end = np.full(capacity, -1, dtype=np.int16)
        self.budget = np.zeros(capacity, dtype=np.float64)
        self.tree = SumTree(capacity)
        self.max_priority = 1.0
        self.pos = 0
        self.count = 0

    def __len__(self) -> int:
        return self.count

    def add(self, seq: list[int], s_len: int, action: int, reward: float, done: bool, end: int = -1,
            budget: float = 0.0) -> None:
        """Store one transition with the highest priority seen so far (so it is replayed soon).

        seq: the path up to the bootstrap state (its length is |s''|); end, budget: its configuration's v_t and B."""
        i = self.pos
        self.seq[i] = -1
        self.seq[i, : len(seq)] = seq
        self.s_len[i], self.boot[i], self.action[i], self.reward[i], self.done[i] = s_len, len(seq), action, reward, done
        self.end[i], self.budget[i] = end, budget
        self.tree.update(np.array([i]), np.array([self.max_priority ** self.alpha]))
        self.pos = (i + 1) % self.capacity
        self.count = min(self.count + 1, self.capacity)

    def sample(self, batch: int, beta: float, rng: np.random.Generator) -> Batch:
        """Stratified proportional sample of ``batch`` transitions with IS weights."""
        total = self.tree.total
        seg = total / batch
        mass = (np.arange(batch) + rng.random(batch)) * seg
        idx = np.minimum(self.tree.find(np.minimum(mass, total * (1 - 1e-12))), self.count - 1)
        p = self.tree.tree[idx + self.tree.size] / total
        w = (self.count * np.maximum(p, 1e-12)) ** (-beta)
        w /= w.max()
        longest = int(self.boot[idx].max())
        return Batch(self.seq[idx, :longest].astype(np.int64), self.s_len[idx].astype(np.int64), self.boot[idx].astype(np.int64),
                     self.action[idx].astype(np.int64), self.reward[idx], self.done[idx], w, idx,
                     self.end[idx].astype(np.int64), self.budget[idx])

    def update_priorities(self, idx: np.ndarray, td: np.ndarray) -> None:
        pr = np.abs(td) + self.eps
        self.max_priority = max(self.max_priority, float(pr.max()))
        self.tree.update(idx, pr ** self.alpha)

    def subset(self, keep: np.ndarray, capacity: int, max_len: int) -> PrioritizedReplay:
        """A new buffer of the transitions where ``keep`` is True (newest last), priorities kept,
        for sequences of up to ``max_len`` vertices (longer ones are dropped)."""
        idx = np.flatnonzero(keep[: self.count] & (self.boot[: self.count] <= max_len))
        if self.count == self.capacity:  # ring buffer: oldest first from pos
            idx = idx[np.argsort((idx - self.pos) % self.capacity, kind="stable")]
        idx = idx[-capacity:]
        out = PrioritizedReplay(capacity, max_len, self.alpha, self.eps)
        n = len(idx)
        width = min(self.max_len, max_len)
        out.seq[:n, :width] = self.seq[idx, :width]
        out.s_len[:n], out.boot[:n], out.action[:n] = self.s_len[idx], self.boot[idx], self.action[idx]
        out.reward[:n], out.done[:n] = self.reward[idx], self.done[idx]
        out.end[:n], out.budget[:n] = self.end[idx], self.budget[idx]
        if n:
            out.tree.update(np.arange(n), self.tree.tree[self.tree.size + idx])
        out.max_priority, out.count, out.pos = self.max_priority, n, n % capacity
        return out

    def state_dict(self) -> dict:
        n = self.count
        return {"capacity": self.capacity, "max_len": self.max_len, "alpha": self.alpha, "eps": self.eps,
                "seq": self.seq[:n].copy(), "s_len": self.s_len[:n].copy(), "boot": self.boot[:n].copy(), "action": self.action[:n].copy(),
                "reward": self.reward[:n].copy(), "done": self.done[:n].copy(),
                "end": self.end[:n].copy(), "budget": self.budget[:n].copy(),
                "priority": self.tree.tree[self.tree.size : self.tree.size + n].copy(),
                "max_priority": self.max_priority, "pos": self.pos, "count": self.count}

    @classmethod
    def from_state_dict(cls, d: dict) -> PrioritizedReplay:
        buf = cls(int(d["capacity"]), int(d["max_len"]), float(d["alpha"]), float(d["eps"]))
        n = int(d["count"])
        buf.seq[:n], buf.s_len[:n], buf.boot[:n], buf.action[:n] = d["seq"], d["s_len"], d["boot"], d["action"]
        buf.reward[:n], buf.done[:n] = d["reward"], d["done"]
        if "end" in d:  # buffers saved before configurations were stored have none
            buf.end[:n], buf.budget[:n] = d["end"], d["budget"]
        if n:
            buf.tree.update(np.arange(n), np.asarray(d["priority"], dtype=np.float64))
        buf.max_priority, buf.pos, buf.count = float(d["max_priority"]), int(d["pos"]), n
        return buf

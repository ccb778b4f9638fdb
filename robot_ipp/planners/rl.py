"""The paper's planner: Q-learning with an LSTM Q-network and constrained exploration.

The only torch importer. Section IV of Wei & Zheng, with the choices the paper leaves open:

- Q-network: normalised (x, y) of each vertex of the partial path -> Linear+ReLU embedding ->
  one LSTM layer -> Linear head with one Q-value per vertex, read off the last cell (Q_o).
  Acting carries the LSTM state from step to step (one cell update per step); training reads
  Q(s) and Q(s') off a single pass over s' (the LSTM is causal, s' = s + [a]).
- Exploitation: argmax(Q_o + Q_m), Q_m = 0 on neighbours of v_k and M = -1e6 elsewhere; an
  infeasible argmax takes Algorithm 1's penalty branch (the environment does that).
- Exploration with probability epsilon: *constrained* picks uniformly from A' preferring vertices
  not yet visited; *naive* (the ablation) picks any neighbour, budget or not.
- Double DQN (online argmax, target value), Huber loss, Adam, hard target copies.
- Proportional prioritised replay (alpha 0.6, beta 0.4 -> 1 over the run).
- epsilon 0.9 -> 0.2 linearly by epoch 50 (an epoch is 50 episodes): the paper's schedule but for
  its end (0.1, ``eps_end=0.1``); runs shorter than 100 epochs reach the end half-way instead.
- gamma = 1: step rewards add up to f_D(P) - f_D([v_s]), exactly the objective; episodes are
  finite because every valid step spends budget.
- Episodes run ``envs`` at a time in lockstep (one batched LSTM step per tick), with
  ``replay_ratio`` gradient steps per environment step; the paper's loop is replay_ratio = 1,
  envs = 1. Batching and a lower replay ratio are what make the speed targets (README).
- Learning and searching (Algorithm 2): a greedy rollout every ``greedy_every`` episodes; the
  answer is the best valid path ever seen, from exploration or rollouts.
- One loop (``learn``) over environments drawn per round: the fixed configuration of a run, or
  configurations drawn at random for a policy (``planners/policy.py``, whose ``CondQNet`` lives
  here with the other torch code).
- Fine-tuning (``init_from``): a trained network's parameters, its walk as the first incumbent,
  epsilon from 0.3.
- The search defaults (since 2026-12-18; before, the "v1 defaults", ``RLOptions.V1``): diverse
  self-imitation of the best walks of three basins (``imitate_elites``, ``elite_distance``);
  Go-Explore returns to prefixes of the runner-up basins' walks on budgets worth 25 steps or
  more (``go_explore``, ``go_explore_from="elites"``, ``go_explore_min_steps``); and local search
  on the answer within the effort (``polish_share`` of the episodes, ``polish_from="elites"``:
  a climb from each kept basin's best walk once training has ended, each trial the GA's
  mutation; ``polish`` climbs on top of the episodes instead). Since 2026-12-24 the climb's
  detours prefer vertices the rest of the walk leaves unvisited (``polish_fresh``), each trial
  scores a walk not scored before (``polish_distinct``), and the climb anneals from 0.05 nats
  (``polish_anneal``); before, the classic climb (``local_search.CLASSIC``), strict gains only.
- Options measured and left off (each documented where it is defined, numbers in the README):
  per-episode rates (``eps_spread``), per-episode value noise (``q_noise``, ``q_noise_decay``),
  Go-Explore's other forms (returns to archived cells, ``go_explore_from="archive"``, or to the
  incumbent's prefixes, ``"best"``; ``go_explore_start``, ``go_explore_end``, ``archive_cells``,
  ``go_explore_learn_return``), the end of runner-up imitation (``elite_until``), a coverage
  map read by the head (``coverage_input``), and climbing trials that shift budget
  (``polish_shift``): measured in part, off.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from robot_ipp.env import IPPEnv
from robot_ipp.errors import UserError, is_int, no_file
from robot_ipp.files import replacing
from robot_ipp.planners import RUN_ONLY_OPTIONS, PlanResult, Problem, Progress, option_name
from robot_ipp.planners.local_search import CLASSIC, Climb, ClimbRule, hill_climb
from robot_ipp.planners.replay import PrioritizedReplay

CHECKPOINT_FORMAT = "robot_ipp.rl/1"
CLIMB_RULE_OPTIONS = frozenset(f"polish_{name}" for name in ClimbRule._fields)
"""the options that change only how the climb moves, ``polish_`` and a field of ``ClimbRule``
(``RLOptions.climb_rule``), not the training or the climb's trials and starts: a kept run's climb
can be replayed with others of them (``benchmarks/rl_variants.py reclimb``)"""
DEFAULT_EPISODES = 5000
EPS_START = 0.9
FINE_TUNE_EPS_START = 0.3


@dataclass(frozen=True)
class RLOptions:
    """Knobs of the RL planner (defaults: the paper's settings where it gives them, and where a
    benchmark showed better: README, RL planner).

    The six search defaults (``imitate_elites`` 3, ``go_explore`` 2 from the runner-up basins on
    walks of 25 steps or more, a climb from each basin in 40 % of the effort) replaced the "v1
    defaults" (``V1``) on 2026-12-18: with them RL is at or above the best baseline's mean in 17
    of the paper's 20 configurations (five seeds each), 14 of 20 with v1's (README, Benchmarks).
    On 2026-12-24 the climb's rule changed (``V2``: the "v2 defaults" climbed classically)."""

    NEUTRAL: ClassVar[dict] = {"eps_spread": 1.0, "q_noise": 0.0, "q_noise_decay": False, "go_explore": 0,
                               "archive_cells": 10, "go_explore_end": 1.0,
                               "go_explore_learn_return": True, "go_explore_start": 0.0,
                               "go_explore_from": "archive", "go_explore_min_steps": 0.0, "polish": 0, "polish_share": 0.0,
                               "polish_from": "best", "polish_shift": 0.0, "polish_fresh": False,
                               "polish_distinct": False, "polish_anneal": 0.0,
                               "imitate_elites": 1, "elite_distance": 0.25, "elite_until": 1.0,
                               "coverage_input": False}
    """options added after benchmark results were recorded, at the value that plans as before
    (``planners.options_fingerprint`` leaves them out there)."""

    V2: ClassVar[dict] = {"polish_fresh": False, "polish_distinct": False, "polish_anneal": 0.0}
    """the "v2 defaults" (2026-12-18 to 2026-12-24) as they differ from today's: the classic climb
    (``local_search.CLASSIC``), the values of the three climb options whose defaults changed on
    2026-12-24 (each its ``NEUTRAL`` value). A kept run of the v2 defaults that climbed names them."""

    V1: ClassVar[dict] = {"imitate_elites": 1, "go_explore": 0, "go_explore_from": "archive",
                          "go_explore_min_steps": 0, "polish_share": 0.0, "polish_from": "best", **V2}
    """the "v1 defaults" (before 2026-12-18): the values of the six options whose defaults changed on
    2026-12-18, and the classic climb of ``V2`` (each its ``NEUTRAL`` value, so a run of them keeps
    its fingerprint; the climb's three are inert in a run that does not climb, as v1's did not). A
    kept run of them names them in its options; ``--set`` them all to plan as v1 did."""

    episodes: int | None = None
    """training episodes N (None: 5000, or the interrupted run's N when resuming). The epsilon
    and beta schedules are laid out over N, so a resumed run keeps its N to continue exactly."""
    exploration: str = "constrained"
    """'constrained' (A', unvisited first) or 'naive' (any neighbour: the paper's ablation)."""
    hidden: int = 64
    """LSTM hidden units."""
    embed: int = 32
    """width of the coordinate embedding fed to the LSTM."""
    dueling: bool = True
    """dueling head (value + advantage) instead of a plain linear head."""
    budget_input: bool = True
    """feed the remaining budget and the slack to v_t with each vertex (see ``QNet``); False: the
    paper's coordinates-only input."""
    conditioned: bool = False
    """a ``CondQNet`` (v_t's coordinates and the budget as input: one network for every
    configuration) instead of a network for this configuration; set by a policy checkpoint."""
    budget_scale: float = 0.0
    """the conditioned network's budget scale S [m] (its training distribution's largest B)."""
    visit_input: bool = False
    """the head also reads each vertex's visit count (a conditioned network always does)."""
    coverage_input: bool = False
    """the head also reads a coverage map: for each vertex u, tanh(sum over the vertices v of the
    partial path (with repeats) of the kernel's correlation k(u, v) / k(u, u)), so how well each
    part of the area is already sampled, which is what a step's MI gain depends on, is read off
    the input instead of inferred from the coordinate sequence by the LSTM. Not the default:
    alone it wins none of RL's losses; with ``imitate_elites=3`` too (AMD EPYC machine) area_two's
    tours rise (the 120 m tour's seeds 0-2 all above GA's mean, the 130 m tour's all on the east
    wing) but its non-tours fall below the defaults (100 m seed 0, 120 m seeds 0-1),
    and on area_one the 45 m non-tour reaches RG's walk in 3 of 5 seeds (5 of 5 without); the
    measurements are in the README (RL planner)."""
    lr: float = 1e-3
    """Adam learning rate."""
    gamma: float = 1.0
    """discount; 1 makes the return the path's MI gain."""
    n_step: int = 3
    """n-step returns (1: the paper's one-step TD target); longer ones carry the end of a walk
    back to its early decisions in fewer updates."""
    batch_size: int = 128
    """transitions per gradient step."""
    buffer_size: int = 50_000
    """replay capacity [transitions]."""
    learning_starts: int = 512
    """transitions stored before the first gradient step."""
    replay_ratio: float = 0.0625
    """gradient steps per environment step (the paper: 1); with batch_size 128 each transition is
    replayed about 8 times. An LSTM step costs the same for 32 or 128 sequences on a CPU, so fewer,
    larger batches are what make the speed targets."""
    target_every: int = 100
    """gradient steps between target-network copies."""
    per_alpha: float = 0.6
    """prioritisation exponent alpha."""
    per_beta0: float = 0.4
    """initial importance-sampling exponent, annealed to 1."""
    eps_start: float | None = None
    """initial exploration rate (None: 0.9, the paper's; 0.3 when fine-tuning with ``init_from``,
    whose network already acts well: at 0.9 its first epochs would be mostly random walks)."""
    eps_end: float = 0.2
    """final exploration rate. The paper's is 0.1 (``eps_end=0.1``); 0.2 reaches the brute-force
    optimum at area_one <0, 26, 40> in 5 of 5 seeds, where 0.1 did in 2 (README, RL planner): with
    self-imitation keeping the greedy walk on the best one, more late exploration is what still
    finds walks in other basins."""
    eps_decay_epochs: int = 50
    """epochs over which epsilon falls (capped at half the run)."""
    eps_spread: float = 1.0
    """per-environment exploration rates (Ape-X style, Horgan et al. 2018): of the ``envs`` episodes
    of a round, the i-th explores with epsilon * eps_spread ** (-i / (envs - 1)), from the schedule's
    rate down to 1 / eps_spread of it (1: every episode at the schedule's rate). Not the default: at 8
    on area_one <0, 26, 40> the near-greedy episodes kept the search on the walk already learned
    (seeds 0 and 1 ended at 26.4469 and 26.3973, against 26.5181 and 26.5638 without it)."""
    q_noise: float = 0.0
    """per-episode value noise [nats]: each episode adds its own fixed draw z ~ N(0, q_noise^2) per
    vertex to the Q-values it exploits with (argmax Q(s, a) + z_a + Q_m), so it keeps preferring the
    same vertices for a whole walk: a coherent alternative to the greedy walk rather than epsilon's
    scattered single steps (in the spirit of randomised value functions, Osband et al. 2016). 0: off.
    Not the default: at 0.3, area_one's 5-seed runs (46 of the sweep's cells at 30-50 m) ended at
    the best walk known in 39 (41 without): it moved seeds between basins (the 45 m non-tour and
    50 m tour gained, the 45 m tour and 40 m and 50 m non-tours lost) and reached the <0, 26, 40>
    optimum in only 3 of 5 seeds. On area_two, seed 0 gained at <0, 0, 120> (27.3971 vs 27.1270)
    and <0, 0, 130> (28.3060 vs 27.9828): one seed each, and single area_two runs moved by as much
    when eps_end changed (-1.6 % to +2.2 %), so not yet evidence (README, RL planner)."""
    q_noise_decay: bool = False
    """anneal the value noise: its standard deviation falls linearly from ``q_noise`` at the first
    episode to 0 at the last, so coherent alternatives are tried while the incumbent is still weak
    and the last episodes search around the best walk with epsilon alone. Not the default: at
    q_noise 0.5 it moved area_two <0, 0, 130> onto the better (east) wing in 3 of 5 seeds (1 of 5
    without; mean 28.1119 vs 28.0246, GA 28.3362), but on area_one's five seed-sensitive
    configurations 17 of 25 runs ended at the best walk known, against 20 of 25 without (README,
    RL planner)."""
    go_explore: int = 2
    """return, then explore (Go-Explore, Ecoffet et al. 2021): of each round's ``envs`` episodes, this
    many first replay the partial walk of a cell drawn uniformly from an archive, then act
    epsilon-greedily from there. A cell is (v_k, the tenth of B spent so far: see ``archive_cells``)
    and holds the highest-MI partial walk any episode has reached it with, so the search keeps
    extending good starts that end away from the greedy walk too. Their transitions go into the
    replay like any others. 0: off (v1). Used by single-configuration runs only: a policy's training
    (``planners/policy.py``) keeps no archive and ignores it. The default, 2, returns to the
    runner-up basins (``go_explore_from``) on long walks only (``go_explore_min_steps``). Measured
    from the archive (v1's other options): at 2, area_two
    <0, 0, 130> ended on the better (east) wing in 9 of 10 seeds (mean 28.2993, 28.1383 without,
    GA 28.2977), but area_one <0, 26, 40> reached the brute-force optimum in 4 of 10 seeds, against
    8 of 10 without (and of seeds 0-4, the 50 m tour reached the best walk known in 4, 2 without,
    the 50 m non-tour in 2, 4 without; area_two <0, 0, 120> averaged 27.3823, 27.1579 without,
    GA 27.2312); at 1, <0, 26, 40> is at 8 of 10 too but the gain at <0, 0, 130> is within seed
    noise (seeds 0-4: mean 28.1138 vs 28.0246, Welch p = 0.47; GA 28.3362). Seed 0 at 2 on area_two's
    other configurations: at or above the defaults' 5-seed mean in nine of ten, but the 140 m tour
    ended at 28.8421, -1.3 % to that mean (29.2114) and below GA's (README, RL planner)."""
    go_explore_start: float = 0.0
    """the fraction of the run before which episodes do not return yet (the archive is filled from
    the first episode): the early, mostly random search runs as without Go-Explore. The defaults
    find area_one <0, 26, 40>'s optimum by episode 900 of 5000 (seeds 0 and 5), while epsilon is
    still high; at 0.3 (go_explore 2), where the first 30 % plans as the defaults do, it is
    reached in 7 of 10 seeds (8 of 10 without Go-Explore, 4 of 10 with returns from the start),
    and area_two <0, 0, 130> ended on the east wing in 3 of 5 seeds (0-4: mean 28.1531, 28.0246
    without Go-Explore, 28.2643 with returns from the start, GA 28.3362) (README, RL planner)."""
    go_explore_end: float = 1.0
    """the fraction of the run after which episodes no longer return (the archive is still kept):
    the rest of the run searches around the best walk with epsilon alone. At 0.5 (go_explore 2)
    area_one <0, 26, 40> reached the optimum in 1 of 5 seeds (README)."""
    go_explore_from: str = "elites"
    """what a returning episode replays: "archive" (v1), the walk of a cell drawn uniformly; "best", a
    prefix of the best walk so far (v_s and at least one step, not the whole walk) of a length
    drawn uniformly, so the episode is a detour from the incumbent (in the spirit of the GA's
    mutation) whose transitions the network learns from; no archive is kept then. Measured with go_explore 2 from
    30 % of the run, seed 0 of area_two <0, 0, 130> ended on the west wing (27.9854) and
    <0, 60, 120> at 29.9084, inside the defaults' 29.89-29.92 (README, RL planner).
    "elites": a prefix, drawn the same way, of one of the runner-up basins' walks (``imitate_elites``
    > 1; none while there is no runner-up, so with ``imitate_elites`` 1 no episode returns and the
    run is the run without Go-Explore), so that exploration searches around those basins too:
    imitation alone keeps their Q-values, but episodes act on the incumbent's and seldom follow
    them (``benchmarks/probe_basin.py``). The default. Without the climb (``polish_share`` 0), with
    go_explore 2 and imitate_elites 3
    (AMD EPYC machine, seed 0 unless said) area_two <0, 60, 120> ended in GA's better basin in 1 of
    2 seeds, though less refined (29.8862; 30.1878 after polish 4000), <0, 0, 140> at 29.3781
    (above RG's 29.0955), <0, 60, 140> at 32.1127 (above GA's 31.8250), <0, 0, 130> on the east
    wing in 2 of 2 seeds (28.3249, 28.2569; GA 28.3362), <0, 0, 120> at 27.1270 and 27.5223 (GA
    27.2312), but <0, 0, 100> at 25.3847, below GA, and on area_one <0, 26, 45> reached RG's walk in 1 of 3
    seeds (E = 3 alone: 5 of 5) (README, "Why RL misses GA's basin")."""
    go_explore_learn_return: bool = True
    """store a returning episode's replayed steps in the replay like any others. False: only the
    steps it takes after the return are stored (Go-Explore's exploration phase does not learn
    from the return itself), so the archive's walks, the best partial walk to each cell and hence
    short-sighted ones, do not pull the Q-values towards themselves. Not the default: at False
    (go_explore 2) area_one <0, 26, 40> reached the brute-force optimum in 5 of 10 seeds, as with
    True (4 of 10), against 8 of 10 without Go-Explore: no sign that the cost of returning there
    comes from what the replayed steps teach the network (README, RL planner)."""
    go_explore_min_steps: float = 25
    """Go-Explore only on long walks: episodes return only when the budget is worth at least this
    many steps, B / (the graph's mean edge length) (``walk_steps``); on shorter problems the run
    plans as without Go-Explore. 0: always (v1). The default, 25 (an int: kept runs name it so, and
    their fingerprint is their options' JSON). The shipped worlds' problems are far apart: area_one's
    12-20 steps (B = 30-50 m, 2.5 m edges), area_two's 33-46 (B = 100-140 m, 3.03 m on average),
    and Go-Explore cost area_one's brute-force optimum in some seeds while it gained on area_two
    (see ``go_explore``), so a threshold between 20 and 33 keeps it to area_two; it is set from
    these two worlds only, with no problem in between measured."""
    archive_cells: int = 10
    """budget bins of a Go-Explore cell: a partial walk that has spent C of B is in bin
    floor(archive_cells * C / B). At 5 (go_explore 2) area_one <0, 26, 40> reached the optimum in
    5 of 10 seeds (README)."""
    polish: int = 0
    """local search on the answer: this many trials of hill climbing from the best walk of the run
    (``planners/local_search.py``: each trial is the GA's mutation, a random sub-walk replaced by
    a random feasible detour, kept only if f_D rises), once training has ended. Its random draws
    come from a generator spawned from the run's at the start, so training is exactly the run
    without it and the answer never falls below that run's. 0: off (the paper's planner); the
    default climbs within the effort instead (``polish_share``). Of v1's 50 kept runs of the defaults it changed one (the 50 m tour's seed 0,
    29.1426 -> RG's 29.2666, from 1000 trials on; the other walks below the best known are other
    loops, still there at 4000); of the defaults' area_two walks kept (seed 0 of the four
    configurations RL loses there) only the 130 m tour's rose, by 0.07 %; after ``go_explore`` 2 it
    gained up to 0.67 % (seed 0, four configurations) (README, RL planner)."""
    polish_share: float = 0.4
    """``polish`` within the run's effort: this share of ``episodes`` is spent on local-search trials
    instead of training, so a run of E episodes trains for E - round(share * E) and then
    hill-climbs for round(share * E) trials (``polish``): E walks generated in all, the paper's
    equal effort with GA's population x generations, where ``polish`` comes on top of the E
    episodes. The schedule (exploration, Go-Explore's and imitation's fractions) spans the
    training episodes; when round(share * E) is 0 (E of 1 or 2 at 0.4) the run only trains. 0: off
    (v1). Not with ``polish``. The default, 0.4. With ``imitate_elites`` 3, ``go_explore`` 2 and
    ``go_explore_from="elites"``, 0.4 ended seed 0 at or above the best baseline's mean in 5 of
    area_two's 10 configurations (the same options without it: 4), above the defaults' seed 0 in 7
    of 8 (yet on those 8 the defaults' seed 0 wins 4, it 3), and below the 10000-episode run in 5
    of 10 (README, "Why RL misses GA's basin")."""
    polish_from: str = "elites"
    """where ``polish`` climbs from: "best" (v1), the best walk of the run (all the trials); "elites" (the default),
    the best walk of each basin ``imitate_elites`` keeps (best first), each with an equal share of
    the trials (the first takes the remainder), the answer the best of their climbs. A runner-up
    basin may climb above the incumbent's: RL's losses to GA on area_two are other basins more than
    less refined walks (README, "Why RL misses GA's basin"), and four climbs of a quarter of the
    trials each gained about what one climb of them all did (of 12 area_two walks, 4000 trials:
    ``benchmarks/climbs.py``). With ``imitate_elites`` 1 "elites" is the best walk alone, so it
    climbs as "best" does; without ``polish`` or ``polish_share`` nothing climbs. After the same training as the best walk's climb (``imitate_elites``
    3, ``go_explore`` 2 from the elites, ``polish_share`` 0.4), higher in 3 of 14 area_two pairs (up
    to +0.94 % at the 100 m tour, a win from GA that six other climbs of the same starts do not
    repeat: ``benchmarks/climbs.py --spread``), equal in 6, lower in 5 by < 0.09 %."""
    polish_shift: float = 0.0
    """the share of the climb's trials that move budget from one part of the walk to another
    (``WalkSpace.shift``: a random sub-walk cut to its shortest leg, then the GA's mutation, whose
    detour may spend what the cut saved); the other trials are the GA's mutation alone, which on a
    walk that spends its whole budget can only trade a sub-walk for one no longer. 0 (the default):
    the mutation alone, no draw made for the choice. Left out of the fingerprint of a run that does
    not climb (``inert``). At 0.5, replaying the climbs of the comparison table's 100 kept runs from
    their start walks (the training unchanged: ``benchmarks/rl_variants.py reclimb``) put RL at or
    above the best baseline in 19 of 20 configurations instead of 17, but area_two's 50 climbs from
    the same starts with another generator for both values (``benchmarks/climbs.py --spread --seeds
    100 --shifts 0 0.5``) rose in 14 and fell in 28 (-0.0106 nats on average, the own draws' +0.0107):
    the flips were the climb's luck, so it stays off (README, "Shifting budget in the climb")."""
    polish_fresh: bool = True
    """the climb's detours prefer vertices the rest of the walk does not visit (``WalkSpace.mutate``'s
    ``fresh``); False: the GA's own detour, which avoids only the vertices it has visited itself
    (the defaults before 2026-12-24). Left out of the fingerprint of a run that does not climb."""
    polish_distinct: bool = True
    """each climbing trial scores a walk its climb has not scored before (``ClimbRule.distinct``: a
    mutant already scored is drawn again, up to ``local_search.REDRAWS`` times); False: such a trial
    is spent unscored, as the climb did before 2026-12-24 (55 % of area_one's trials at ⟨0, 26,
    40⟩). The trials are the run's effort either way. Left out of the fingerprint of a run that
    does not climb."""
    polish_anneal: float = 0.05
    """the climb's annealing temperature [nats] at its first trial, falling linearly to 0
    (``ClimbRule.anneal``: a walk delta nats worse than the current one is taken with probability
    exp(delta / T)); 0: strict gains only, no draw made for acceptance (the defaults before
    2026-12-24). 0.05 was the better of 0.02 and 0.05 on area_two's kept starts. Left out of the
    fingerprint of a run that does not climb."""
    epoch_episodes: int = 50
    """episodes per epoch (learning-curve resolution)."""
    envs: int = 10
    """episodes run in lockstep."""
    greedy_every: int = 10
    """K: a greedy rollout every K episodes."""
    imitate_every: int = 10
    """self-imitation: every this many episodes the best walk so far goes into the replay again, as
    the transitions of an episode that took it (0: never, the paper's loop). The best walk is often
    found early, by exploration, and a FIFO replay would forget it (area_two: 50 000 transitions are
    about 1200 episodes); replayed, it keeps the greedy policy near it, and epsilon-exploration then
    searches around the best walk instead of around a worse one. No extra episodes or gradient steps."""
    imitate_elites: int = 3
    """diverse self-imitation: keep the best walks of up to this many basins (``Elites``: walks whose
    vertex sets differ by a Jaccard distance of at least ``elite_distance``) and, at each imitation,
    store the best walk and, in turn, one of the other basins' best walks. The Q-values along each
    kept basin's walk then stay those of a good walk, so an exploratory step into that basin is
    followed greedily along its walk, and exploration goes on refining the runner-up basins instead
    of only the incumbent's. 1: the best walk only (v1). The default, 3. With v1's other options: at 3, area_one's 50 runs
    (seeds 0-4) end at the best walk known in 49 (45 without; the 50 m tour 5 of 5, 2 without) but
    the 40 m non-tour at the brute-force optimum in 7 of 10 seeds (8 without), and on area_two only
    a few configurations are measured (the 130 m tour: mean 28.2563 against 28.0246 without and
    GA's 28.3362; the 140 m tour's seeds 0-1: 28.8270 and 29.0688, below the 29.2114 without and
    RG's 29.0955) (README, RL planner)."""
    elite_distance: float = 0.25
    """the Jaccard distance between vertex sets from which two walks are in different basins."""
    elite_until: float = 1.0
    """the fraction of the run during which runner-up basins are imitated (``imitate_elites`` > 1);
    after it only the best walk is, as with ``imitate_elites=1``: basins are explored early and the
    incumbent's refined late. Measured at 0.5 (E = 3) on area_two only: the 140 m tour's seeds 0-1
    end at 28.9413 and 29.0067, still below RG's 29.0955 (README, RL planner)."""
    imitate_start: int = 0
    """episodes before self-imitation begins. A trade-off on area_one <0, 26, 40> (5 seeds, 5000
    episodes): from the start, 2 of 5 seeds reach the optimum (3 lock onto the first good walk they
    found); from episode 2500 (where epsilon reaches its end), 3 of 5, as many as the paper's loop.
    From the start wins on the larger budgets and on area_two (README, RL planner)."""
    mask_value: float = -1e6
    """M: Q_m for non-neighbours."""
    grad_clip: float = 10.0
    """gradient-norm clip."""
    device: str = "cpu"
    """torch device: cpu or cuda."""
    checkpoint: str | None = None
    """write the final checkpoint here, and one every ``checkpoint_every`` episodes."""
    checkpoint_every: int = 1000
    """episodes between periodic checkpoints."""
    resume: str | None = None
    """continue the run saved in this checkpoint."""
    init_from: str | None = None
    """fine-tune: start from the trained network of this checkpoint (a run of another budget, start
    or terminal on the same world) instead of a random one; its network shape is adopted."""
    init_replay: bool = False
    """with ``init_from``: also start from its replay buffer, keeping the transitions that are
    valid in this configuration (same start, budget and terminal rules)."""
    stop: Callable[[], bool] | None = field(default=None, compare=False, repr=False)
    """polled between rounds; True checkpoints and returns early (Ctrl-C)."""

    def inert(self) -> frozenset[str]:
        """options that cannot change this run, left out of its fingerprint: the climb's rule
        (``CLIMB_RULE_OPTIONS``) when it does not climb, so a run that only trains keeps the
        fingerprint it had before those options."""
        return frozenset() if climb_trials(self) else CLIMB_RULE_OPTIONS

    def climb_rule(self) -> ClimbRule:
        """How this run's climb moves (``local_search.ClimbRule``)."""
        return ClimbRule(**{name: getattr(self, f"polish_{name}") for name in ClimbRule._fields})

    @property
    def n_episodes(self) -> int:
        """``episodes`` once the run has resolved it (``plan_rl``, ``train_policy``): the N the
        schedules are laid out over."""
        if self.episodes is None:
            raise ValueError("RLOptions.episodes is resolved by the run (plan_rl, train_policy) before it is read")
        return self.episodes

    def __post_init__(self) -> None:
        # a whole number of steps is held as an int, so 25.0 has the default's fingerprint (25: the
        # fingerprint is the options' JSON, where 25 and 25.0 differ)
        if isinstance(self.go_explore_min_steps, float) and self.go_explore_min_steps.is_integer():
            object.__setattr__(self, "go_explore_min_steps", int(self.go_explore_min_steps))


# ------------------------------------------------------------------------------ network


class QNet(nn.Module):
    """LSTM Q-network over the coordinates of a partial path; one Q-value per vertex.

    dueling: Q = V(s) + A(s, a) - mean_a A(s, a) (Wang et al. 2016), so the many near-equal
    Q-values of one state share a value estimate and the head resolves their small differences.

    budget (optional, a ``BudgetContext``): each step's input also carries the remaining budget
    B_r / B and the slack (B_r - ShortestPath(v, v_t)) / B. Both are functions of the partial
    path, so the state is unchanged; the network is told what it would otherwise have to infer
    by summing edge lengths inside the LSTM, which is what decides how long a detour still fits.

    coverage (optional, the vertices' kernel correlations): the head also reads the coverage map
    of ``RLOptions.coverage_input``, computed from the visit counts.

    The recurrent state returned by ``step`` is (h, c, last vertex, length so far, v_t, B, visit
    counts, None without ``visits`` or ``coverage``); select rows of it with ``select_state``.
    ``forward`` and ``step`` take each sequence's v_t and B (``end``, ``budget``), which only
    ``CondQNet`` reads.
    """

    # buffers (register_buffer), declared for the type checker
    coords: torch.Tensor  # (n, 2) vertex coordinates, normalised
    edge_len: torch.Tensor  # (n, n) edge lengths [m] (with ``budget``)
    to_end: torch.Tensor  # (n,) shortest-path lengths to v_t [m] (with ``budget``)
    correlation: torch.Tensor  # (n, n) kernel correlations (with ``coverage``)
    value: nn.Linear | None

    def __init__(self, coords: torch.Tensor, hidden: int, embed: int, dueling: bool = True,
                 budget: BudgetContext | None = None, in_features: int | None = None, visits: bool = False,
                 coverage: torch.Tensor | None = None):
        super().__init__()
        self.register_buffer("coords", coords)
        self.with_budget = budget is not None
        if budget is not None:
            self.register_buffer("edge_len", budget.edge_len)
            self.register_buffer("to_end", budget.to_end)
            self.budget = float(budget.budget)
        self.embed = nn.Sequential(nn.Linear(in_features or (4 if self.with_budget else 2), embed), nn.ReLU())
        self.lstm = nn.LSTM(embed, hidden, batch_first=True)
        self.head = nn.Linear(hidden, coords.shape[0])
        self.value = nn.Linear(hidden, 1) if dueling else None
        self.with_visits = visits
        self.with_coverage = coverage is not None
        if coverage is not None:
            self.register_buffer("correlation", coverage)
        if self.counts_visits:  # only then: each new layer draws its initial weights
            self._widen()

    @property
    def counts_visits(self) -> bool:
        """whether the recurrent state carries each vertex's visit count (read by the head)."""
        return self.with_visits or self.with_coverage

    def _widen(self) -> None:
        """Size the head for what it reads besides the LSTM's output: with ``visits``, how often each
        vertex has been visited (capped at 3), so what a revisit is worth (little) is read off the
        input instead of remembered by the LSTM; with a coverage matrix, the coverage map (see
        ``RLOptions.coverage_input``)."""
        n, hidden = self.coords.shape[0], self.lstm.hidden_size
        width = hidden + n * (int(self.with_visits) + int(self.with_coverage))
        self.head = nn.Linear(width, n)
        self.value = nn.Linear(width, 1) if self.value is not None else None

    def _q(self, out: torch.Tensor, visits: torch.Tensor | None = None) -> torch.Tensor:
        parts = [out]
        if visits is not None:  # given exactly when counts_visits
            if self.with_visits:
                parts.append(torch.clamp(visits, max=3.0) / 3.0)
            if self.with_coverage:
                parts.append(torch.tanh(visits @ self.correlation))
        if len(parts) > 1:
            out = torch.cat(parts, dim=-1)
        adv = self.head(out)
        if self.value is None:
            return adv
        return self.value(out) + adv - adv.mean(dim=-1, keepdim=True)

    def _features(self, ids: torch.Tensor, spent: torch.Tensor, end: torch.Tensor | None = None,
                  budget: torch.Tensor | None = None) -> torch.Tensor:
        x = self.coords[ids]
        if not self.with_budget:
            return x
        rem = (self.budget - spent) / self.budget
        return torch.cat([x, rem.unsqueeze(-1), (rem - self.to_end[ids] / self.budget).unsqueeze(-1)], dim=-1)

    def forward(self, seq: torch.Tensor, end: torch.Tensor | None = None, budget: torch.Tensor | None = None) -> torch.Tensor:
        """seq: (B, L) vertex ids (padding anywhere after the real ids) -> Q (B, L, n)."""
        ids = seq.clamp(min=0)
        spent = torch.zeros(ids.shape, dtype=torch.float32, device=ids.device)
        if self.with_budget:
            spent[:, 1:] = torch.cumsum(self.edge_len[ids[:, :-1], ids[:, 1:]], dim=1)
        out, _ = self.lstm(self.embed(self._features(ids, spent, end, budget)))
        visits = torch.cumsum(F.one_hot(ids, self.coords.shape[0]).float(), dim=1) if self.counts_visits else None
        return self._q(out, visits)

    def step(self, ids: torch.Tensor, state=None, end: torch.Tensor | None = None, budget: torch.Tensor | None = None):
        """Feed one vertex per sequence: ids (B,) -> Q (B, n) and the new recurrent state. The first
        step (state None) takes v_t and B of each sequence; later steps carry them in the state."""
        visits = None
        if state is None:
            hc, spent = None, torch.zeros(ids.shape, dtype=torch.float32, device=ids.device)
        else:
            h, c, last, spent, end, budget, visits = state
            hc = (h, c)
            if self.with_budget:
                spent = spent + self.edge_len[last, ids]
        if self.counts_visits:
            hot = F.one_hot(ids, self.coords.shape[0]).float()
            visits = hot if visits is None else visits + hot
        out, (h, c) = self.lstm(self.embed(self._features(ids, spent, end, budget)).unsqueeze(1), hc)
        return self._q(out[:, 0], visits), (h, c, ids, spent, end, budget, visits)


class CondQNet(QNet):
    """One Q-network for every <v_s, v_t, B> of a world (what the paper leaves as future work).

    Each step's input is the vertex's coordinates, v_t's coordinates, the remaining budget
    B_r / S and the slack (B_r - ShortestPath(v, v_t)) / S, with one world-wide budget scale S [m]
    (not the run's B, so that budgets stay comparable across configurations). v_s is the first
    vertex of the sequence, so the LSTM sees it too. The head also reads the visit counts (see
    ``QNet``): revisits gain little MI, in every configuration alike. Trained by ``train_policy`` on configurations
    drawn at random; plans an unseen one zero-shot (``plan_zero_shot``) or fine-tunes from there.
    """

    shortest: torch.Tensor  # (n, n) shortest-path lengths [m], a buffer

    def __init__(self, coords: torch.Tensor, edge_len: torch.Tensor, shortest: torch.Tensor, scale: float,
                 hidden: int, embed: int, dueling: bool = True):
        super().__init__(coords, hidden, embed, dueling, in_features=6, visits=True)
        self.with_budget = True
        self.register_buffer("edge_len", edge_len)
        self.register_buffer("shortest", shortest)
        self.scale = float(scale)

    def _features(self, ids, spent, end=None, budget=None):
        if end is None or budget is None:
            raise ValueError("a conditioned Q-network needs each sequence's v_t and B")
        shape = (-1,) + (1,) * (ids.dim() - 1)  # ids: (B,) one step or (B, L) sequences
        end, budget = end.view(shape), budget.view(shape)
        x, xt = self.coords[ids], self.coords[end].expand(*ids.shape, 2)
        rem = (budget - spent) / self.scale
        slack = rem - self.shortest[ids, end] / self.scale
        return torch.cat([x, xt, rem.unsqueeze(-1), slack.unsqueeze(-1)], dim=-1)


def select_state(state, rows: torch.Tensor):
    """The recurrent state of ``QNet.step`` for the given batch rows."""
    h, c, last, spent, end, budget, visits = state

    def pick(t):
        return None if t is None else t[rows]

    return h[:, rows], c[:, rows], last[rows], spent[rows], pick(end), pick(budget), pick(visits)


@dataclass(frozen=True)
class BudgetContext:
    """What a budget-aware QNet needs of its problem: (n, n) edge lengths, (n,) ShortestPath(v, v_t), B."""

    edge_len: torch.Tensor
    to_end: torch.Tensor
    budget: float

    @classmethod
    def of(cls, problem: Problem) -> BudgetContext:
        w = problem.world
        return cls(torch.tensor(w.adjacency, dtype=torch.float32),
                   torch.tensor(w.shortest[:, problem.end], dtype=torch.float32), float(problem.budget))


def world_fingerprint(problem: Problem) -> str:
    w = problem.world
    h = hashlib.sha256(np.ascontiguousarray(w.vertices).tobytes() + np.ascontiguousarray(w.edges).tobytes())
    return h.hexdigest()[:16]


def normalised_coords(problem: Problem) -> torch.Tensor:
    v = problem.world.vertices
    centre = (v.max(axis=0) + v.min(axis=0)) / 2
    scale = max(float(np.max(v.max(axis=0) - v.min(axis=0))) / 2, 1e-9)
    return torch.tensor((v - centre) / scale, dtype=torch.float32)


def resolve_device(name: str) -> torch.device:
    """``--device``: cpu, or cuda / cuda:N where torch sees that GPU; anything else is one line."""
    try:
        dev = torch.device(name)
    except RuntimeError:
        raise UserError(f"unknown torch device '{name}'; use cpu or cuda") from None
    if dev.type not in ("cpu", "cuda"):
        raise UserError(f"--device {name}: robot-ipp runs on cpu or cuda, not {dev.type}; use --device cpu or cuda")
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise UserError("--device cuda asked for, but torch sees no CUDA GPU here; use --device cpu")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise UserError(f"--device {name}: torch sees {torch.cuda.device_count()} CUDA GPU(s) here (cuda:0 to "
                            f"cuda:{torch.cuda.device_count() - 1})")
    return dev


# ------------------------------------------------------------------------- training state


@dataclass
class TrainState:
    """Everything a run needs to continue exactly where it stopped (round boundaries only)."""

    qnet: QNet
    target: QNet
    optim: torch.optim.Optimizer
    replay: PrioritizedReplay
    episodes: int = 0
    env_steps: int = 0
    updates: int = 0
    update_credit: float = 0.0
    best_mi: float = -np.inf
    best_path: list[int] | None = None
    curve: list[dict] = field(default_factory=list)
    epoch_rewards: list[float] = field(default_factory=list)
    epoch_valid: list[bool] = field(default_factory=list)
    elapsed_s: float = 0.0
    """training time [s] before this process picked the run up (non-zero after --resume)."""
    archive: dict = field(default_factory=dict)
    """Go-Explore cells (see ``RLOptions.go_explore``): (v_k, budget bin) -> (f, partial walk)."""
    elites: Elites | None = None
    """the best walks of distinct basins (``RLOptions.imitate_elites`` > 1), or None."""
    seed: int | None = None
    """the seed of the generator the run began with (``run_seed``): a resumed run keeps its
    checkpoint's, whatever generator resumes it (None: not known, as in checkpoints before it)."""

    def offer(self, f: float, path: list[int]) -> None:
        if f > self.best_mi:
            self.best_mi, self.best_path = float(f), list(path)
        if self.elites is not None:
            self.elites.offer(f, path)


@dataclass
class Elites:
    """The best walks of up to ``size`` basins, best first: a walk is in the basin of each kept
    walk whose vertex set is within Jaccard distance ``distance`` of its own (clearing, Petrowski
    1996). A walk better than every kept walk of its basin replaces them; a walk of a new basin
    joins and the worst basin beyond ``size`` is dropped."""

    size: int
    distance: float
    walks: list[tuple[float, list[int]]] = field(default_factory=list)

    def offer(self, f: float, path: list[int]) -> None:
        verts = set(path)
        near = [i for i, (_, p) in enumerate(self.walks) if jaccard_distance(verts, set(p)) < self.distance]
        if any(self.walks[i][0] >= f for i in near):
            return
        kept = [w for i, w in enumerate(self.walks) if i not in near]
        kept.append((float(f), list(path)))
        kept.sort(key=lambda w: -w[0])
        self.walks = kept[: self.size]


def jaccard_distance(a: set, b: set) -> float:
    return 1.0 - len(a & b) / len(a | b)


NETWORK_OPTIONS = ("hidden", "embed", "dueling", "budget_input", "conditioned", "budget_scale", "visit_input",
                   "coverage_input")
"""The RLOptions that fix a Q-network's shape: a checkpoint's are adopted by runs that load it."""


def _network_options(opts: RLOptions) -> dict:
    return {k: getattr(opts, k) for k in NETWORK_OPTIONS}


def checkpoint_network(blob: dict) -> dict:
    """A checkpoint's network options (checkpoints written before an option existed lack it)."""
    return {"budget_input": False, "conditioned": False, "budget_scale": 0.0, "visit_input": False,
            "coverage_input": False, **blob["network"]}


def make_qnet(problem: Problem, opts: RLOptions) -> QNet:
    coords = normalised_coords(problem)
    if opts.conditioned:
        w = problem.world
        return CondQNet(coords, torch.tensor(w.adjacency, dtype=torch.float32), torch.tensor(w.shortest, dtype=torch.float32),
                        opts.budget_scale, opts.hidden, opts.embed, opts.dueling)
    return QNet(coords, opts.hidden, opts.embed, opts.dueling, BudgetContext.of(problem) if opts.budget_input else None,
                visits=opts.visit_input, coverage=vertex_correlation(problem) if opts.coverage_input else None)


def vertex_correlation(problem: Problem) -> torch.Tensor:
    """The kernel's correlation between the world's vertices, k(u, v) / k(u, u): (n, n) float32
    (computed in float64, the GP's precision; the network runs in float32)."""
    xv = problem.model.xv
    k = problem.model.kernel(xv, xv)
    return torch.tensor(k / np.diag(k)[:, None], dtype=torch.float32)


def run_seed(rng: np.random.Generator) -> int | None:
    """The seed ``rng`` was made from by ``default_rng(seed)``; None for a generator made otherwise
    (from a list of numbers, or spawned)."""
    seq = rng.bit_generator.seed_seq
    if isinstance(seq, np.random.SeedSequence) and isinstance(seq.entropy, int) and not seq.spawn_key:
        return int(seq.entropy)
    return None


def new_state(problem: Problem, opts: RLOptions, rng: np.random.Generator, device: torch.device, max_len: int) -> TrainState:
    """Fresh networks, optimiser and replay; a conditioned network reads only ``problem``'s world."""
    with torch.random.fork_rng(devices=[]):  # no global torch RNG state leaks out
        torch.manual_seed(int(rng.integers(2**31)))
        qnet = make_qnet(problem, opts).to(device)
    target = make_qnet(problem, opts).to(device)
    target.load_state_dict(qnet.state_dict())
    optim = torch.optim.Adam(qnet.parameters(), lr=opts.lr)
    elites = Elites(opts.imitate_elites, opts.elite_distance) if opts.imitate_elites > 1 else None
    return TrainState(qnet, target, optim, PrioritizedReplay(opts.buffer_size, max_len, opts.per_alpha), elites=elites,
                      seed=run_seed(rng))


def save_checkpoint(path: str | Path, st: TrainState, problem: Problem, opts: RLOptions, rng: np.random.Generator,
                    elapsed_s: float, policy: dict | None = None, polish_rng: np.random.Generator | None = None) -> None:
    """Atomic write: a crash mid-save leaves the previous checkpoint intact. elapsed_s: training time so far [s].
    policy: a conditioned network trained across configurations (``planners.policy``) saves its
    configuration space and evaluations here, and no problem. polish_rng: ``polish``'s generator,
    spawned at the run's start (a resumed run's own generator would spawn another)."""
    path = Path(path)
    rep = {k: (torch.from_numpy(np.ascontiguousarray(v)) if isinstance(v, np.ndarray) else v)
           for k, v in st.replay.state_dict().items()}
    blob = {
        "format": CHECKPOINT_FORMAT,
        "world": {"name": problem.world.name, "n_vertices": problem.world.n_vertices, "fingerprint": world_fingerprint(problem)},
        "problem": None if policy is not None else {"start": problem.start, "end": problem.end, "budget": problem.budget},
        "policy": policy,
        "network": _network_options(opts),
        "options": {f.name: getattr(opts, f.name) for f in fields(opts) if f.name not in ("stop", "resume", "checkpoint")},
        "qnet": st.qnet.state_dict(), "target": st.target.state_dict(), "optim": st.optim.state_dict(),
        "replay": rep, "rng": rng.bit_generator.state,
        "polish_rng": None if polish_rng is None else polish_rng.bit_generator.state,
        "counters": {"episodes": st.episodes, "env_steps": st.env_steps, "updates": st.updates,
                     "update_credit": st.update_credit, "elapsed_s": elapsed_s},
        "best": {"mi": st.best_mi, "path": st.best_path},
        "curve": st.curve, "epoch_rewards": st.epoch_rewards, "epoch_valid": st.epoch_valid,
        "archive": [[v, b, f, p] for (v, b), (f, p) in st.archive.items()],
        "elites": None if st.elites is None else [[f, p] for f, p in st.elites.walks],
        "seed": st.seed,
    }
    with replacing(path, "wb") as fh:  # (it makes the folder)
        torch.save(blob, fh)


#: what every checkpoint of CHECKPOINT_FORMAT has held since the first (``save_checkpoint``; the
#: later keys, such as ``policy`` and ``polish_rng``, are read with defaults)
CHECKPOINT_KEYS = ("world", "problem", "network", "options", "qnet", "target", "optim", "replay", "rng", "counters",
                   "best", "curve", "epoch_rewards", "epoch_valid")


def load_checkpoint(path: str | Path) -> dict:
    """Read a checkpoint written by ``save_checkpoint``; one-line UserError if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise UserError(no_file(path, "checkpoint"))
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types for a damaged file
        raise UserError(f"checkpoint {path} is not readable ({type(e).__name__}); it may be truncated") from None
    if not isinstance(blob, dict) or blob.get("format") != CHECKPOINT_FORMAT:
        raise UserError(f"{path} is not a robot-ipp RL checkpoint")
    missing = [k for k in CHECKPOINT_KEYS if k not in blob]
    if missing:
        raise UserError(f"checkpoint {path} lacks {', '.join(missing)}: it was not written by robot-ipp, or was "
                        "edited; train it again")
    return blob


def checkpoint_replay(blob: dict) -> PrioritizedReplay:
    """The replay buffer saved in a checkpoint read by ``load_checkpoint``."""
    return PrioritizedReplay.from_state_dict({k: (v.numpy() if torch.is_tensor(v) else v) for k, v in blob["replay"].items()})


def check_compatible(blob: dict, problem: Problem, path: str | Path) -> None:
    w = blob["world"]
    if w["name"] != problem.world.name or w["fingerprint"] != world_fingerprint(problem):
        raise UserError(f"checkpoint {path} belongs to world {w['name']} ({w['n_vertices']} vertices), not {problem.world.name}")


def restore_state(blob: dict, problem: Problem, opts: RLOptions, rng: np.random.Generator, device, path) -> TrainState:
    check_compatible(blob, problem, path)
    p = blob["problem"]
    if p is None:
        raise UserError(f"checkpoint {path} is a policy trained across configurations; fine-tune from it with "
                        "--init-from instead of --resume")
    if (p["start"], p["end"]) != (problem.start, problem.end) or abs(p["budget"] - problem.budget) > 1e-9:
        raise UserError(f"checkpoint {path} is a run of <{p['start']}, {p['end']}, {p['budget']:g}>; resume it with those "
                        f"--start/--end/--budget")
    # the network's shape is the checkpoint's, whatever the current options say
    st = new_state(problem, replace(opts, **checkpoint_network(blob)), np.random.default_rng(0), device, 1)
    st.qnet.load_state_dict(blob["qnet"])
    st.target.load_state_dict(blob["target"])
    st.optim.load_state_dict(blob["optim"])
    st.replay = checkpoint_replay(blob)
    rng.bit_generator.state = blob["rng"]
    c = blob["counters"]
    st.episodes, st.env_steps, st.updates = int(c["episodes"]), int(c["env_steps"]), int(c["updates"])
    st.update_credit, st.elapsed_s = float(c["update_credit"]), float(c["elapsed_s"])
    st.best_mi, st.best_path = float(blob["best"]["mi"]), blob["best"]["path"]
    st.curve, st.epoch_rewards, st.epoch_valid = list(blob["curve"]), list(blob["epoch_rewards"]), list(blob["epoch_valid"])
    st.archive = {(int(v), int(b)): (float(f), list(p)) for v, b, f, p in blob.get("archive", [])}
    if st.elites is not None:
        st.elites.walks = [(float(f), list(p)) for f, p in blob.get("elites") or []]
    seed = blob.get("seed")
    st.seed = seed if is_int(seed) else None
    return st


def init_state(problem: Problem, opts: RLOptions, rng: np.random.Generator, device, max_len: int) -> tuple[TrainState, RLOptions]:
    """A fresh run whose Q-network (and target) starts from ``opts.init_from``'s trained network.

    The problem's own buffers (coordinates, edge lengths, distances to v_t, B) are kept; only the
    learned parameters are copied. Returns the state and the options with the checkpoint's network
    shape. One-line UserError for a checkpoint of another world or of another shape."""
    path = opts.init_from
    if path is None:
        raise ValueError("init_state needs opts.init_from")
    src = load_checkpoint(path)
    check_compatible(src, problem, path)
    opts = replace(opts, **checkpoint_network(src))
    st = new_state(problem, opts, rng, device, max_len)
    learned = dict(st.qnet.named_parameters())
    params = {k: v for k, v in src["qnet"].items() if k in learned}
    if set(params) != set(learned):
        raise UserError(f"checkpoint {path} has another network shape (parameters {sorted(set(learned) ^ set(params))} "
                        "differ); train a new base run")
    try:
        st.qnet.load_state_dict(params, strict=False)
    except RuntimeError:
        raise UserError(f"checkpoint {path} has another network shape than this world's Q-network; "
                        "train a new base run") from None
    st.target.load_state_dict(st.qnet.state_dict())
    if opts.init_replay:
        rep = checkpoint_replay(src)
        st.replay = rep.subset(valid_transitions(rep, problem), opts.buffer_size, max_len)
    return st, opts


def valid_transitions(rep: PrioritizedReplay, problem: Problem) -> np.ndarray:
    """Mask of stored transitions that are transitions of ``problem``'s MDP too: the walk starts at
    v_s, meets v_t only as its last vertex and then is done, ends an episode only at v_t, and every
    step kept the budget rule B_r >= Length + ShortestPath(a, v_t)."""
    w = problem.world
    el, sp, end = w.adjacency, w.shortest[:, problem.end], problem.end
    keep = np.zeros(len(rep), dtype=bool)
    for i in range(len(rep)):
        seq = rep.seq[i, : rep.boot[i]].astype(np.int64)
        last_is_end = seq[-1] == end and len(seq) > 1
        if seq[0] != problem.start or (end in seq[1:-1]) or bool(rep.done[i]) != last_is_end:
            continue
        spent = np.concatenate([[0.0], np.cumsum(el[seq[:-1], seq[1:]])])
        keep[i] = bool(np.all(spent + sp[seq] <= problem.budget + 1e-9))
    return keep


# ------------------------------------------------------------------------------ the loop


def epsilon(opts: RLOptions, episode: int) -> float:
    decay = max(1, min(opts.eps_decay_epochs * opts.epoch_episodes, opts.n_episodes // 2))
    start = EPS_START if opts.eps_start is None else opts.eps_start
    return start + (opts.eps_end - start) * min(1.0, episode / decay)


def episode_epsilons(opts: RLOptions, eps: float) -> np.ndarray:
    """The exploration rate of each of a round's ``envs`` episodes (see ``eps_spread``)."""
    return eps * opts.eps_spread ** (-np.arange(opts.envs) / max(1, opts.envs - 1))


def noise_scale(opts: RLOptions, episode: int) -> float:
    """The value noise's standard deviation at ``episode`` (see ``q_noise`` and ``q_noise_decay``)."""
    if not opts.q_noise_decay:
        return opts.q_noise
    return opts.q_noise * max(0.0, 1.0 - episode / opts.n_episodes)


def episode_noise(opts: RLOptions, k: int, n: int, rng: np.random.Generator, episode: int = 0) -> np.ndarray:
    """Each of k episodes' fixed value noise over the n vertices (see ``q_noise``), for a round
    that starts at ``episode``: (k, n), or zeros of shape (k, 1) without drawing from ``rng`` when
    it is off (runs plan as before it)."""
    if opts.q_noise > 0:
        return rng.normal(0.0, noise_scale(opts, episode), (k, n)).astype(np.float32)
    return np.zeros((k, 1), dtype=np.float32)


def walk_steps(problem: Problem) -> float:
    """How many steps the budget is worth: B / the mean length of the graph's edges."""
    lengths = list(problem.world.edge_length.values())
    return problem.budget / (sum(lengths) / len(lengths))


def go_explore_applies(problem: Problem, opts: RLOptions) -> bool:
    """Whether a run on ``problem`` returns to archived walks (``go_explore``, ``go_explore_min_steps``;
    from the runner-up basins only when ``imitate_elites`` keeps some)."""
    if opts.go_explore_from == "elites" and opts.imitate_elites < 2:
        return False
    return opts.go_explore > 0 and walk_steps(problem) >= opts.go_explore_min_steps


def archive_cell(env: IPPEnv, cells: int) -> tuple[int, int]:
    """The Go-Explore cell of ``env``'s partial walk: (v_k, budget bin)."""
    return env.path[-1], int(cells * env.evaluator.cost / env.budget)


def archive_offer(archive: dict, env: IPPEnv, f: float, cells: int) -> None:
    """Keep ``env``'s partial walk (MI f) as its cell's walk if it is the cell's first or best."""
    key = archive_cell(env, cells)
    held = archive.get(key)
    if held is None or f > held[0]:
        archive[key] = (float(f), list(env.path))


def archive_returns(walks: list[list[int]] | None, k: int, n: int, rng: np.random.Generator) -> list[list[int] | None]:
    """The partial walk each of a round's k episodes first replays (None: none): the last
    min(n, k) draw one of ``walks`` uniformly; nothing is drawn when there are none."""
    goals: list[list[int] | None] = [None] * k
    if walks:
        for i in range(k - min(n, k), k):
            goals[i] = walks[int(rng.integers(len(walks)))]
    return goals


def incumbent_prefixes(best: list[int] | None) -> list[list[int]]:
    """The best walk's prefixes of 2 to len - 1 vertices, the walks to return to (go_explore_from="best")."""
    return [] if not best else [best[:j] for j in range(2, len(best))]


def runner_ups(elites: Elites | None, best: list[int] | None) -> list[list[int]]:
    """The kept basins' walks other than the best walk ``best``, best first (none without elites)."""
    return [] if elites is None else [p for _, p in elites.walks if p != best]


def elite_prefixes(elites: Elites | None, best: list[int] | None) -> list[list[int]]:
    """The prefixes (as ``incumbent_prefixes``) of the runner-up basins' walks, the walks to return
    to with go_explore_from="elites"; the incumbent's basin is left out."""
    return [q for p in runner_ups(elites, best) for q in incumbent_prefixes(p)]


def return_walks(opts: RLOptions, st: TrainState, archive: dict | None) -> list[list[int]]:
    """The partial walks a round's returning episodes draw from (``go_explore_from``): the archive's
    cells, the runner-up basins' prefixes or the incumbent's."""
    if archive is not None:
        return [p for _, p in archive.values()]
    if opts.go_explore_from == "elites":
        return elite_prefixes(st.elites, st.best_path)
    return incumbent_prefixes(st.best_path)


def explore(env: IPPEnv, visited: set[int], naive: bool, rng: np.random.Generator) -> int:
    """A random action: naive = any neighbour; constrained = A', unvisited vertices first."""
    nbrs = env.world.neighbours[env.path[-1]]
    if naive:
        return int(nbrs[rng.integers(len(nbrs))])
    valid = env.valid_actions()
    if not valid:  # only at a tour's start with a budget too small for any loop
        return int(nbrs[0])
    fresh = [a for a in valid if a not in visited]
    pool = fresh or valid
    return int(pool[rng.integers(len(pool))])


def train_step(st: TrainState, opts: RLOptions, rng: np.random.Generator, mask: torch.Tensor, beta: float, device) -> float:
    """One double-DQN gradient step on a prioritised batch; returns the loss."""
    b = st.replay.sample(opts.batch_size, beta, rng)
    seq = torch.from_numpy(b.seq).to(device)
    rows = torch.arange(len(seq), device=device)
    s_len = torch.from_numpy(b.s_len).to(device)
    boot = torch.from_numpy(b.boot).to(device)
    ctx = (torch.from_numpy(b.end).to(device), torch.from_numpy(b.budget).to(device, torch.float32))
    q_all = st.qnet(seq, *ctx)
    q_sa = q_all[rows, s_len - 1, torch.from_numpy(b.action).to(device)]
    with torch.no_grad():
        nxt = boot - 1  # s'' is read at |s''| - 1; done rows are ignored below
        last = seq[rows, nxt].clamp(min=0)
        a_star = (q_all[rows, nxt] + mask[last]).argmax(dim=1)
        q_next = st.target(seq, *ctx)[rows, nxt, a_star]
        done = torch.from_numpy(b.done).to(device)
        disc = opts.gamma ** (boot - s_len).float()
        y = torch.from_numpy(b.reward).to(device, torch.float32) + disc * (~done).float() * q_next
    w = torch.from_numpy(b.weight).to(device, torch.float32)
    loss = (w * F.smooth_l1_loss(q_sa, y, reduction="none")).mean()
    st.optim.zero_grad(set_to_none=True)
    loss.backward()
    nn.utils.clip_grad_norm_(st.qnet.parameters(), opts.grad_clip)
    st.optim.step()
    st.replay.update_priorities(b.slot, (q_sa - y).detach().cpu().numpy())
    st.updates += 1
    if st.updates % opts.target_every == 0:
        st.target.load_state_dict(st.qnet.state_dict())
    return float(loss.detach())


def store_n_step(replay: PrioritizedReplay, pending: list[tuple[int, int, float]], path: list[int], done: bool,
                 opts: RLOptions, end: int = -1, budget: float = 0.0) -> None:
    """Move finished n-step windows from ``pending`` into the replay (all of them when done);
    end, budget: the episode's v_t and B."""
    while pending and (done or len(pending) >= opts.n_step):
        s_len, a, _ = pending[0]
        ret = sum(opts.gamma**j * r for j, (_, _, r) in enumerate(pending))
        replay.add(path, s_len, a, ret, done, end, budget)
        pending.pop(0)


def store_walk(replay: PrioritizedReplay, path: list[int], rewards: list[float], opts: RLOptions,
               end: int, budget: float) -> None:
    """Store a valid walk's transitions (rewards[i]: the reward of stepping to path[i + 1]) as an
    episode that took it would have: n-step windows, the last one done."""
    pending: list[tuple[int, int, float]] = []
    for i, (a, r) in enumerate(zip(path[1:], rewards)):
        pending.append((i + 1, a, r))
        store_n_step(replay, pending, path[: i + 2], i == len(rewards) - 1, opts, end, budget)


def elite_turn(elites: Elites | None, best: list[int], turn: int) -> list[int] | None:
    """The runner-up basin's walk imitated at imitation number ``turn`` (in rotation), or None."""
    others = [p for p in runner_ups(elites, best) if len(p) > 1]
    return others[turn % len(others)] if others else None


def walk_rewards(env: IPPEnv, path: list[int]) -> list[float]:
    """The per-step rewards of a valid walk in ``env``'s configuration."""
    env.reset()
    return [env.step(a)[1] for a in path[1:]]


@torch.no_grad()
def greedy_rollout(env: IPPEnv, qnet: QNet, mask_np: np.ndarray | None, device,
                   constrained: bool = False) -> tuple[bool, float, list[int]]:
    """Follow argmax(Q_o + Q_m) from v_s; returns (valid, f_D, path). constrained: the argmax runs
    over A' only (the zero-shot rollout of a policy; ``mask_np`` is then unused), so the walk is
    always valid."""
    env.reset()
    q, hc = qnet.step(torch.tensor([env.start], device=device), None, *config_tensors([env], device))
    while True:
        if constrained:
            valid = env.valid_actions()
            if not valid:  # a tour whose budget fits no loop: the empty tour
                return True, float(env.f0), [env.start]
            qv = q[0].cpu().numpy()
            a = int(max(valid, key=lambda v: qv[v]))
        else:
            if mask_np is None:
                raise ValueError("greedy_rollout needs mask_np unless constrained")
            a = int((q[0].cpu().numpy() + mask_np[env.path[-1]]).argmax())
        _, _, done, _, info = env.step(a)
        if done:
            return bool(info["valid"]), float(info["f"]), list(env.path)
        q, hc = qnet.step(torch.tensor([a], device=device), hc)


def config_tensors(envs: list[IPPEnv], device) -> tuple[torch.Tensor, torch.Tensor]:
    """(v_t, B) of each environment's configuration, the context of ``QNet.step``."""
    return (torch.tensor([e.end for e in envs], dtype=torch.long, device=device),
            torch.tensor([e.budget for e in envs], dtype=torch.float32, device=device))


def neighbour_mask(problem: Problem, opts: RLOptions) -> np.ndarray:
    """Q_m: 0 on the neighbours of each vertex, M elsewhere; (n, n) float32."""
    n = problem.world.n_vertices
    mask_np = np.full((n, n), opts.mask_value, dtype=np.float32)
    for u, nb in enumerate(problem.world.neighbours):
        mask_np[u, nb] = 0.0
    return mask_np


def learn(st: TrainState, opts: RLOptions, rng: np.random.Generator, device, draw: Callable[[int], list[IPPEnv]],
          after_round: Callable[[int, int], None], save: Callable[[], None] | None, progress: Progress | None,
          mask_np: np.ndarray, keep_best: bool = True, go_explore: bool = False) -> bool:
    """Algorithm 2's loop until ``st.episodes`` reaches ``opts.episodes``: rounds of ``opts.envs``
    episodes in lockstep on the environments ``draw(k)`` returns (reset, one per episode), epsilon-
    greedy acting, n-step transitions into the replay, ``replay_ratio`` gradient steps per step,
    learning-curve epochs. ``after_round(before, k)`` runs after each round (greedy rollouts);
    ``save`` writes a checkpoint every ``checkpoint_every`` episodes and on a stop. keep_best:
    offer every valid episode's walk to ``st`` (False for a policy: its episodes are of many
    configurations). go_explore: returning episodes (``opts.go_explore`` of them per round; one
    configuration's runs only, see ``go_explore_applies``). Returns True when ``opts.stop`` ended
    the run early."""
    t0 = time.perf_counter()
    mask = torch.from_numpy(mask_np).to(device)
    naive = opts.exploration == "naive"
    last_ckpt = st.episodes // opts.checkpoint_every
    returns = keep_best and go_explore
    archive = st.archive if returns and opts.go_explore_from == "archive" else None  # kept only when drawn from
    while st.episodes < opts.n_episodes:
        eps = epsilon(opts, st.episodes)
        eps_rows = episode_epsilons(opts, eps)
        beta = opts.per_beta0 + (1.0 - opts.per_beta0) * min(1.0, st.episodes / opts.n_episodes)
        k = min(opts.envs, opts.n_episodes - st.episodes)
        envs = draw(k)
        active = list(range(k))
        visited = [{e.start} for e in envs]
        noise = episode_noise(opts, k, len(mask_np), rng, st.episodes)
        returning = opts.go_explore_start * opts.n_episodes <= st.episodes < opts.go_explore_end * opts.n_episodes
        walks = None
        if returns and returning:
            walks = return_walks(opts, st, archive)
        goals = archive_returns(walks, k, opts.go_explore, rng)
        pending: list[list[tuple[int, int, float]]] = [[] for _ in range(k)]  # (|s|, a, r) not yet stored
        ret = [e.f0 for e in envs]
        with torch.no_grad():
            starts = torch.tensor([e.start for e in envs], dtype=torch.long, device=device)
            q, hc = st.qnet.step(starts, None, *config_tensors(envs, device))
        while active:
            q_np = q.cpu().numpy()
            cont, cont_rows, fed = [], [], []
            for row, i in enumerate(active):
                env = envs[i]
                goal = goals[i]
                if goal is not None and len(env.path) < len(goal):  # returning to the drawn cell
                    a = goal[len(env.path)]
                elif rng.random() < eps_rows[i]:
                    a = explore(env, visited[i], naive, rng)
                else:
                    a = int((q_np[row] + noise[i] + mask_np[env.path[-1]]).argmax())
                s_len = len(env.path)
                _, r, done, _, info = env.step(a)
                if opts.go_explore_learn_return or goal is None or s_len >= len(goal):
                    pending[i].append((s_len, a, r))
                store_n_step(st.replay, pending[i], env.path, done, opts, env.end, env.budget)
                st.env_steps += 1
                ret[i] += r
                if done:
                    if keep_best and info["valid"]:
                        st.offer(info["f"], env.path)
                    st.epoch_rewards.append(ret[i])
                    st.epoch_valid.append(bool(info["valid"]))
                else:
                    if archive is not None:
                        archive_offer(archive, env, info["f"], opts.archive_cells)
                    visited[i].add(a)
                    cont.append(i)
                    cont_rows.append(row)
                    fed.append(a)
            st.update_credit += opts.replay_ratio * len(active)
            while st.update_credit >= 1.0 and len(st.replay) >= max(opts.learning_starts, opts.batch_size):
                train_step(st, opts, rng, mask, beta, device)
                st.update_credit -= 1.0
            active = cont
            if active:
                with torch.no_grad():
                    sel = torch.tensor(cont_rows, device=device)
                    q, hc = st.qnet.step(torch.tensor(fed, device=device), select_state(hc, sel))
        before = st.episodes
        st.episodes += k
        after_round(before, k)
        while len(st.epoch_rewards) >= opts.epoch_episodes:
            m = opts.epoch_episodes
            st.curve.append({"epoch": len(st.curve) + 1, "episodes": before + k - len(st.epoch_rewards) + m,
                             "avg_reward": float(np.mean(st.epoch_rewards[:m])), "valid_frac": float(np.mean(st.epoch_valid[:m])),
                             "best_mi": st.best_mi, "epsilon": eps,
                             "wall_s": st.elapsed_s + time.perf_counter() - t0})
            del st.epoch_rewards[:m], st.epoch_valid[:m]
        if progress is not None:
            progress(st.episodes, opts.n_episodes, {"best_mi": st.best_mi, "eps": eps})
        stop = opts.stop is not None and opts.stop()
        if save is not None and (st.episodes // opts.checkpoint_every > last_ckpt or stop):
            last_ckpt = st.episodes // opts.checkpoint_every
            save()
        if stop:
            return True
    return False


def check_count(name: str, v, least: int, what: str = "") -> None:
    """One-line UserError unless ``v`` is an integer (not a bool) >= ``least``; ``what`` says what it counts."""
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < least:
        raise UserError(f"{option_name(name)} must be an integer >= {least}{what}, got {v!r}")


def check_options(opts: RLOptions) -> None:
    if opts.exploration not in ("constrained", "naive"):
        raise UserError(f"exploration must be 'constrained' or 'naive', got '{opts.exploration}'")
    if opts.n_episodes < 1:
        raise UserError(f"{option_name('episodes')} must be >= 1, got {opts.episodes}")
    if not opts.eps_spread >= 1.0:
        raise UserError(f"eps_spread must be >= 1 (the ratio of the highest to the lowest exploration rate), got {opts.eps_spread}")
    for name, least, what in (("go_explore", 0, ""), ("archive_cells", 1, ""), ("polish", 0, " (local-search trials)"),
                              ("imitate_elites", 1, " (basins whose best walks are imitated)")):
        check_count(name, getattr(opts, name), least, what)
    if not 0.0 <= opts.polish_share < 1.0:
        raise UserError(f"{option_name('polish_share')} must be in [0, 1) (a share of the run's episodes), got {opts.polish_share}")
    if opts.polish_share and opts.polish:
        raise UserError(f"give {option_name('polish')} (trials on top of the episodes) or {option_name('polish_share')} "
                        f"(trials taken from them), not both: polish_share is {opts.polish_share}; set it to 0 to climb "
                        "on top of the episodes")
    if not opts.go_explore_min_steps >= 0.0:
        raise UserError(f"go_explore_min_steps must be >= 0 (steps of the mean edge length), got {opts.go_explore_min_steps}")
    if not 0.0 <= opts.go_explore_end <= 1.0:
        raise UserError(f"go_explore_end must be in [0, 1] (a fraction of the run), got {opts.go_explore_end}")
    if not 0.0 <= opts.polish_shift <= 1.0:
        raise UserError(f"{option_name('polish_shift')} must be in [0, 1] (the share of climbing trials that move budget), got {opts.polish_shift}")
    for name in ("polish_fresh", "polish_distinct"):
        if not isinstance(getattr(opts, name), bool):
            raise UserError(f"{option_name(name)} must be true or false, got {getattr(opts, name)!r}")
    if isinstance(opts.polish_anneal, bool) or not isinstance(opts.polish_anneal, (int, float)) or \
            not 0.0 <= opts.polish_anneal < math.inf:
        raise UserError(f"{option_name('polish_anneal')} must be >= 0 and finite (the climb's first temperature, nats), "
                        f"got {opts.polish_anneal}")
    if opts.polish_from not in ("best", "elites"):
        raise UserError(f"{option_name('polish_from')} must be 'best' or 'elites', got {opts.polish_from!r}")
    if opts.go_explore_from not in ("archive", "best", "elites"):
        raise UserError(f"go_explore_from must be 'archive', 'best' or 'elites', got {opts.go_explore_from!r}")
    if not 0.0 <= opts.go_explore_start <= opts.go_explore_end:
        raise UserError(f"go_explore_start must be in [0, go_explore_end = {opts.go_explore_end}] (a fraction of the run), "
                        f"got {opts.go_explore_start}")
    if not 0.0 < opts.elite_distance <= 1.0:
        raise UserError(f"elite_distance must be in (0, 1] (a Jaccard distance), got {opts.elite_distance}")
    if not 0.0 <= opts.elite_until <= 1.0:
        raise UserError(f"elite_until must be in [0, 1] (a fraction of the run), got {opts.elite_until}")
    if not opts.q_noise >= 0.0:
        raise UserError(f"q_noise must be >= 0 (the standard deviation of per-episode value noise), got {opts.q_noise}")
    if opts.resume and opts.init_from:
        raise UserError("--resume continues a run and --init-from starts a new one from a trained network; give one")
    if opts.init_replay and not opts.init_from:
        raise UserError("--init-replay needs --init-from CHECKPOINT")


RESUME_OWN_OPTIONS = RUN_ONLY_OPTIONS | {"init_replay", "device", "episodes", "eps_start"}
"""what a resumed run takes from its own call; every other option comes from the checkpoint
(``episodes`` and ``eps_start`` too, unless given: see ``plan_rl``)."""


def resumed_options(opts: RLOptions, blob: dict) -> RLOptions:
    """The options an interrupted run was started with, so that it continues as it began even
    when a default has changed since (an option newer than the checkpoint takes its NEUTRAL
    value, the one that plans as before it existed)."""
    saved = blob["options"]
    kw = {f.name: saved[f.name] for f in fields(RLOptions) if f.name not in RESUME_OWN_OPTIONS and f.name in saved}
    kw.update({k: v for k, v in RLOptions.NEUTRAL.items() if k not in saved})
    return replace(opts, **kw)


def torch_cpu() -> str:
    """The vector kernels torch runs on this processor ("AVX2", "AVX512", ...): what a cell records as
    ``torch_cpu``, and a sign of the processor kind, whose rounding RL runs and climbs replay exactly."""
    return torch.backends.cpu.get_cpu_capability()


def share_trials(opts: RLOptions) -> int:
    """The climbing trials ``polish_share`` takes from the episodes: none when the share rounds to 0,
    and never all of them (at least one training episode)."""
    episodes = DEFAULT_EPISODES if opts.episodes is None else opts.episodes
    return min(round(opts.polish_share * episodes), episodes - 1) if opts.polish_share else 0


def climb_trials(opts: RLOptions) -> int:
    """The climbing trials of a run of ``opts``: ``polish`` on top of the episodes, or its share."""
    return opts.polish or share_trials(opts)


def within_effort(opts: RLOptions) -> RLOptions:
    """``polish_share`` as the run it stands for: fewer training episodes and that many ``polish``
    trials (what a checkpoint records, so a resumed run goes on as it began)."""
    if not opts.polish_share:
        return opts
    trials = share_trials(opts)
    return replace(opts, episodes=opts.n_episodes - trials, polish=trials, polish_share=0.0)


def polish_starts(st: TrainState, opts: RLOptions) -> list[list[int]]:
    """The walks ``polish`` climbs from (``RLOptions.polish_from``), the run's best walk first."""
    best = list(st.best_path or ())  # a run that found no walk has raised before its climb
    if opts.polish_from != "elites" or st.elites is None:
        return [best]
    return [best] + [list(w) for _, w in st.elites.walks if list(w) != best][: st.elites.size - 1]


def climb_each(problem: Problem, starts: list[list[int]], rng: np.random.Generator, trials: int,
               ask: Callable[[int, float], bool] | None = None, rule: ClimbRule = CLASSIC) -> list[Climb]:
    """One hill climb from each walk of ``starts`` in turn, ``trials`` shared equally (the first takes
    the remainder), all drawing from ``rng``, each moving by ``rule`` (``hill_climb``). ``ask(trials run so far in all, the best f_D so far)``,
    when given, is asked before each trial; True ends the climbs there (the list then holds the
    climbs begun, the last one cut short)."""
    share, extra = divmod(trials, len(starts))
    out: list[Climb] = []
    halted, ran, best = False, 0, -np.inf

    def step(trial: int, f: float) -> bool:
        nonlocal halted
        halted = halted or (ask is not None and ask(ran + trial, max(best, f)))
        return halted

    for i, w in enumerate(starts):
        if halted:
            break
        n = share + (extra if i == 0 else 0)
        out.append(hill_climb(problem, w, rng, n, None if ask is None else step, rule))
        ran, best = ran + n, max(best, out[-1].mi)
    return out


CLIMB_REPORT_EVERY = 100
"""climbing trials between two progress reports of ``plan_rl``'s climb"""


def climb_generator(rng: np.random.Generator) -> np.random.Generator:
    """``polish``'s generator: spawned from the run's before training, so training draws exactly what
    the run without ``polish`` draws, and a run's climb can be replayed from its seed alone."""
    return rng.spawn(1)[0]


def plan_rl(problem: Problem, rng: np.random.Generator, opts: RLOptions, progress: Progress | None = None) -> PlanResult:
    """Train on <v_s, v_t, B> for ``opts.episodes`` episodes; return the best valid path seen."""
    blob = load_checkpoint(opts.resume) if opts.resume else None
    if blob is not None:
        saved = blob["options"].get("exploration", "constrained")
        if saved != opts.exploration:  # the plan would name the planner asked for, not the one that ran
            raise UserError(f"checkpoint {opts.resume} is a run of {saved} exploration; resume it with --planner "
                            f"{'rl-naive' if saved == 'naive' else 'rl'}")
        opts = resumed_options(opts, blob)
    if opts.episodes is None:
        opts = replace(opts, episodes=int(blob["options"]["episodes"]) if blob else DEFAULT_EPISODES)
    if opts.eps_start is None:  # a resumed run keeps its schedule
        saved = blob["options"].get("eps_start") if blob else None
        opts = replace(opts, eps_start=saved if saved is not None else
                       (FINE_TUNE_EPS_START if opts.init_from else EPS_START))
    check_options(opts)
    opts = within_effort(opts)
    polish_rng = climb_generator(rng) if opts.polish else None  # before training: the run's own stream is untouched
    device = resolve_device(opts.device)
    t0 = time.perf_counter()
    model = problem.model
    envs = [IPPEnv(model, problem.start, problem.end, problem.budget) for _ in range(opts.envs)]
    probe = IPPEnv(model, problem.start, problem.end, problem.budget)
    max_len = envs[0].max_len
    if blob is not None:
        st = restore_state(blob, problem, opts, rng, device, opts.resume)
        if polish_rng is not None and blob.get("polish_rng") is not None:  # the stream spawned when the run began
            polish_rng.bit_generator.state = blob["polish_rng"]
    else:
        st, opts = init_state(problem, opts, rng, device, max_len) if opts.init_from else \
            (new_state(problem, opts, rng, device, max_len), opts)
        if problem.start == problem.end:
            st.offer(envs[0].f0, [problem.start])  # the empty tour is valid
        if opts.init_from:  # fine-tuning starts from the trained network's own walk (always valid)
            st.offer(*greedy_rollout(probe, st.qnet, None, device, constrained=True)[1:])
    mask_np = neighbour_mask(problem, opts)

    def draw(k: int) -> list[IPPEnv]:
        for e in envs[:k]:
            e.reset()
        return envs[:k]

    rewards: dict[tuple[int, ...], list[float]] = {}  # each imitated walk's step rewards, computed once

    def imitate(path: list[int]) -> None:
        key = tuple(path)
        if key not in rewards:
            if len(rewards) > 64:
                rewards.clear()
            rewards[key] = walk_rewards(probe, path)
        store_walk(st.replay, path, rewards[key], opts, problem.end, problem.budget)

    def after_round(before: int, k: int) -> None:
        if st.episodes // opts.greedy_every > before // opts.greedy_every:
            valid, f, path = greedy_rollout(probe, st.qnet, mask_np, device)
            if valid:
                st.offer(f, path)
        best = st.best_path
        if opts.imitate_every and best is not None and len(best) > 1 and st.episodes >= opts.imitate_start and \
                st.episodes // opts.imitate_every > before // opts.imitate_every:
            imitate(best)
            runner_up = elite_turn(st.elites, best, st.episodes // opts.imitate_every)
            if runner_up is not None and st.episodes <= opts.elite_until * opts.n_episodes:
                imitate(runner_up)

    def save() -> None:  # passed on only with a checkpoint
        if opts.checkpoint is not None:
            save_checkpoint(opts.checkpoint, st, problem, opts, rng, st.elapsed_s + time.perf_counter() - t0,
                            polish_rng=polish_rng)

    go_explore = go_explore_applies(problem, opts)
    interrupted = learn(st, opts, rng, device, draw, after_round, save if opts.checkpoint else None, progress, mask_np,
                        go_explore=go_explore)
    wall = st.elapsed_s + time.perf_counter() - t0
    if opts.checkpoint:
        save_checkpoint(opts.checkpoint, st, problem, opts, rng, wall, polish_rng=polish_rng)
    if st.best_path is None:
        raise UserError(f"no valid path found in {st.episodes} episodes ({opts.exploration} exploration); "
                        f"train for more --episodes")
    path, mi, trials = st.best_path, st.best_mi, 0
    extra: dict[str, object] = {}
    if polish_rng is not None and not interrupted:  # a stopped run climbs once it is resumed and trained to its end
        starts, trained, stopped = polish_starts(st, opts), st.episodes, False

        def ask(ran: int, best: float) -> bool:  # between trials: the bar goes on to the whole effort; Ctrl-C stops
            nonlocal stopped
            if progress is not None and ran % CLIMB_REPORT_EVERY == 0:
                progress(trained + ran, trained + opts.polish, {"best_mi": max(best, st.best_mi), "climbed": ran})
            stopped = opts.stop is not None and bool(opts.stop())
            return stopped

        t_climb = time.perf_counter()
        climbs = climb_each(problem, starts, polish_rng, opts.polish, ask, opts.climb_rule())
        if stopped:  # the trained answer stands; the checkpoint keeps the climb's generator as it began
            interrupted = True
        else:
            won = max(range(len(climbs)), key=lambda i: climbs[i].mi)  # the first of equals: the incumbent's
            path, mi, trials = climbs[won].path, climbs[won].mi, opts.polish
            extra["polish"] = {"trials": opts.polish, "mi_before": st.best_mi, "steps": climbs[won].steps,
                               "starts": [[model.f(w), c.mi] for w, c in zip(starts, climbs)], "won": won,
                               "start_walks": starts}
            extra["climb_s"] = time.perf_counter() - t_climb  # of wall_s (not in "polish": runs differ in it)
            if progress is not None:
                progress(trained + trials, trained + trials, {"best_mi": mi, "climbed": trials})
        wall = st.elapsed_s + time.perf_counter() - t0
    return PlanResult(path, mi, problem.world.check_path(path), wall, st.episodes,
                      {"curve": st.curve, "updates": st.updates, "env_steps": st.env_steps, "interrupted": interrupted,
                       "exploration": opts.exploration, "go_explore": go_explore,
                       "torch_cpu": torch_cpu(), "seed": st.seed, **extra},
                      st.episodes + trials)  # walks generated: episodes, then climbing trials

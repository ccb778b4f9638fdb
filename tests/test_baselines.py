"""The paper's baselines (rg, greedy, ga) and the walk space they share, against oracles."""

import itertools

import networkx as nx
import numpy as np
import pytest

from robot_ipp.env import BUDGET_EPS
from robot_ipp.errors import UserError
from robot_ipp.planners import REGISTRY, Problem, check_answer, make_options, run_planner
from robot_ipp.planners.genetic import _GA, GAOptions
from robot_ipp.planners.greedy import SteinerRouter
from robot_ipp.planners.recursive_greedy import RGOptions, _RecursiveGreedy
from robot_ipp.planners.walks import WalkSpace
from robot_ipp.reward import RewardModel
from robot_ipp.world import load_world

FAST = {"rl": {"episodes": 200}, "rl-naive": {"episodes": 200}, "ga": {"generations": 10}}


@pytest.fixture(scope="module")
def model(area_one):
    return RewardModel.for_world(area_one, "paper")


@pytest.fixture(scope="module")
def optima(model):
    return {(end, b): run_planner("brute", Problem(model, 0, end, b), np.random.default_rng(0))
            for end, b in ((0, 16.0), (0, 22.0), (26, 22.0), (26, 25.0))}


@pytest.fixture(scope="module")
def policy_path(model, tmp_path_factory):
    """A short policy run for the zero-shot planner (it plans from a trained conditioned network)."""
    from robot_ipp.planners.policy import ConfigSpace, train_policy
    from robot_ipp.planners.rl import RLOptions

    out = tmp_path_factory.mktemp("policy") / "policy.pt"
    train_policy(model, ConfigSpace(10.0, 30.0), RLOptions(episodes=100), np.random.default_rng(0), str(out), n_eval=2)
    return str(out)


def effort_count(name: str, res) -> int:
    """What the planner ``name`` scored, in its unit of ``bench.paper.EFFORT_UNIT``, from its run's
    own record: RL its episodes (no climbing here), GA its distinct walks (at most population x
    generations), greedy and RG their evaluations, brute force its complete walks, a zero-shot
    policy its one rollout."""
    if name.startswith("rl"):
        return FAST[name]["episodes"]
    if name == "ga":
        assert 0 < res.extra["walks_scored"] <= 100 * FAST["ga"]["generations"]
        return res.extra["walks_scored"]
    key = {"greedy": "evaluations", "rg": "evaluations", "brute": "walks"}.get(name)
    return 1 if name == "policy" else res.extra[key]


@pytest.mark.parametrize("name", sorted(REGISTRY))
@pytest.mark.parametrize("end,budget", [(0, 16.0), (0, 22.0), (26, 22.0), (26, 25.0)])
def test_every_planner_is_valid_and_at_most_the_brute_force_optimum(model, optima, name, end, budget, request):
    problem = Problem(model, 0, end, budget)
    fast = dict(FAST.get(name, {}))
    if name == "policy":
        fast["init_from"] = request.getfixturevalue("policy_path")
    try:
        res = run_planner(name, problem, np.random.default_rng(3), make_options(name, **fast))
    except UserError as e:
        # only the ablation may fail: it rarely stumbles on a walk ending at v_t within 2-5 m of slack
        assert name == "rl-naive" and end != 0 and "no valid path found" in str(e)
        return
    assert res.cost == pytest.approx(check_answer(problem, res.path))
    assert res.mi == pytest.approx(model.f_direct(res.path), rel=1e-9)
    assert res.mi <= optima[(end, budget)].mi * (1 + 1e-9)
    assert res.effort == effort_count(name, res), res.effort  # each planner's own count of what it scored
    if not name.startswith("rl"):  # (RL's determinism has its own test)
        again = run_planner(name, problem, np.random.default_rng(3), make_options(name, **fast))
        assert again.path == res.path  # seeded and deterministic


def test_baselines_reach_the_optimum_on_a_small_budget(model, optima):
    # the budget-16 tour is small enough that every search of the paper should find it
    opt = optima[(0, 16.0)].mi
    for name in ("ga", "rg"):
        res = run_planner(name, Problem(model, 0, 0, 16.0), np.random.default_rng(0), make_options(name))
        assert res.mi == pytest.approx(opt, rel=1e-9), name


@pytest.mark.parametrize("end,budget", [(0, 22.0), (26, 25.0)])
def test_brute_time_limit_returns_a_valid_incomplete_walk(model, optima, end, budget, monkeypatch):
    """--time-limit: the clock is read after every node, so the search stops at the first node
    past the limit (a fake clock that ticks 1 s a reading: 64.5 s is passed at node 65, long
    before the CHECK_EVERY nodes of a progress report) and returns the best walk so far: valid,
    marked incomplete, fewer walks than the complete search, at most its optimum."""
    from robot_ipp.planners import brute_force

    ticks = iter(range(10**9))
    monkeypatch.setattr(brute_force, "_now", lambda: float(next(ticks)))
    problem = Problem(model, 0, end, budget)
    full = optima[(end, budget)]
    assert full.extra["complete"] and full.extra["nodes"] > 65  # so the limit cuts the search short
    assert brute_force.CHECK_EVERY > 65
    res = run_planner("brute", problem, np.random.default_rng(0), make_options("brute", time_limit=64.5))
    assert res.extra["complete"] is False and res.extra["nodes"] == 65
    assert 0 < res.extra["walks"] < full.extra["walks"]
    assert res.cost == pytest.approx(check_answer(problem, res.path))
    assert res.mi == pytest.approx(model.f_direct(res.path), rel=1e-9) and res.mi <= full.mi * (1 + 1e-9)


def test_brute_reports_progress_every_check_every_nodes(model, optima, monkeypatch):
    """Progress comes every CHECK_EVERY nodes (64 here), with or without a time limit, and its
    best MI never falls."""
    from robot_ipp.planners import brute_force

    monkeypatch.setattr(brute_force, "CHECK_EVERY", 64)
    problem = Problem(model, 0, 0, 22.0)
    total = optima[(0, 22.0)].extra["nodes"]
    for limit in (None, 1e6):
        seen: list[tuple[int, float]] = []
        res = run_planner("brute", problem, np.random.default_rng(0), make_options("brute", time_limit=limit),
                          lambda walks, _, info, seen=seen: seen.append((info["nodes"], info["best_mi"])))
        assert res.extra["complete"] and res.extra["nodes"] == total
        assert [n for n, _ in seen] == list(range(64, total + 1, 64))
        assert all(a <= b for (_, a), (_, b) in zip(seen, seen[1:]))


def test_brute_time_limit_before_any_walk_falls_back_to_the_shortest_walk(area_one, model, monkeypatch):
    """A non-tour stopped before any walk reached v_t (here: at its first node) answers the
    shortest walk to v_t, a valid walk, still marked incomplete."""
    from robot_ipp.planners import brute_force

    ticks = iter(range(10**9))
    monkeypatch.setattr(brute_force, "_now", lambda: float(next(ticks)))
    far = int(np.argmax(area_one.shortest[0]))
    problem = Problem(model, 0, far, float(area_one.shortest[0, far]) + 10.0)
    res = run_planner("brute", problem, np.random.default_rng(0), make_options("brute", time_limit=0.0))
    assert res.extra == {"complete": False, "walks": 0, "nodes": 1}
    assert res.path == area_one.shortest_path(0, far)
    assert res.mi == pytest.approx(model.f_direct(res.path), rel=1e-9)


def test_check_answer_rejects_walks_through_the_terminal(model):
    problem = Problem(model, 0, 26, 60.0)
    w = model.world
    via = w.shortest_path(0, 26) + w.shortest_path(26, 0)[1:] + w.shortest_path(0, 26)[1:]
    with pytest.raises(AssertionError, match="passes v_t"):
        check_answer(problem, via)


# ---------------------------------------------------------------------------- walk space


def test_walk_space_legs_avoid_the_terminal(model):
    world = model.world
    space = WalkSpace(Problem(model, 0, 26, 40.0))
    g = world.graph.copy()
    g.remove_node(26)
    for a, b in itertools.product(range(0, world.n_vertices, 3), repeat=2):
        if 26 in (a, b):
            assert space.dist[a, b] == pytest.approx(world.shortest[a, b])
            continue
        leg = space.leg(a, b)
        assert leg[0] == a and leg[-1] == b and 26 not in leg
        assert model.world.check_path(leg) == pytest.approx(nx.dijkstra_path_length(g, a, b)) == pytest.approx(space.dist[a, b])


@pytest.mark.parametrize("seed", range(5))
def test_random_walk_stays_in_budget_and_stops_at_its_goal(model, seed):
    space = WalkSpace(Problem(model, 0, 26, 40.0))
    rng = np.random.default_rng(seed)
    for src, dst, budget in ((0, 26, 40.0), (5, 12, 15.0), (3, 3, 10.0)):
        walk = space.random_walk(src, dst, budget, rng)
        assert walk[0] == src and walk[-1] == dst and dst not in walk[1:-1]
        assert 26 not in walk[1:-1] and model.world.check_path(walk) <= budget + 1e-9
        model.world.check_path(walk)
    # a detour that cannot fit says so
    assert space.random_walk(0, 12, space.dist[0, 12] - 0.5, rng) is None


# ------------------------------------------------------------------------------ recursive greedy


def _reference_rg(model, space, prefix, s, t, budget, depth, step, f=None):
    """The recursion written out plainly (no shortcuts, f_D of whole walks): the oracle for RG.
    ``f``: f_D of a walk (model.f, or a cache of it: the recursion scores a few walks many times)."""
    f = f or model.f
    base = f(prefix)
    if space.dist[s, t] > budget + 1e-9:
        return None
    best = (f(prefix + space.leg(s, t)[1:]) - base, space.leg(s, t)[1:])
    if depth == 0:
        return best
    for v in range(model.world.n_vertices):
        if v == space.end and v != t or space.dist[s, v] + space.dist[v, t] > budget + 1e-9:
            continue
        b1, b1_max = space.dist[s, v], budget - space.dist[v, t]
        splits = list(np.arange(b1, b1_max + 1e-9, step))
        if splits[-1] < b1_max - 1e-9:
            splits.append(b1_max)
        for b in splits:
            first = _reference_rg(model, space, prefix, s, v, b, depth - 1, step, f)
            if first is None:
                continue
            p1 = prefix + first[1]
            second = _reference_rg(model, space, p1, v, t, budget - model.world.check_path(p1) + model.world.check_path(prefix), depth - 1, step, f)
            if second is not None and v == space.end:
                second = (0.0, [])  # the first half has arrived at v_t: the walk ends there
            if second is not None and f(p1 + second[1]) - base > best[0] + 1e-12:
                best = (f(p1 + second[1]) - base, first[1] + second[1])
    return best


def _cached_f(model):
    """model.f remembered per walk."""
    seen: dict[tuple[int, ...], float] = {}

    def f(walk):
        key = tuple(walk)
        if key not in seen:
            seen[key] = model.f(list(walk))
        return seen[key]

    return f


@pytest.mark.parametrize("world,end,budget,depth,step", [
    ("area_one", 0, 12.0, 1, 2.0), ("area_one", 26, 24.0, 1, 2.0), ("area_one", 0, 10.0, 2, 2.0), ("area_one", 26, 23.0, 2, 2.0),
    ("area_one", 5, 20.0, 2, 3.0),  # its best needs a first half of the off-grid last split, B - C(v -> t)
    ("area_two", 0, 16.0, 2, 5.0),  # its best needs a second half of B - C(P1) > B - B1 (mixed edge lengths)
])
def test_rg_equals_the_plain_recursion(world, end, budget, depth, step, request):
    """RG's gain is the plain recursion's, also with split steps the edge lengths are no multiple
    of, where the grid's last split is off it and first halves spend less than their split."""
    model = RewardModel.for_world(request.getfixturevalue(world), "paper")
    problem = Problem(model, 0, end, budget)
    rg = _RecursiveGreedy(problem, RGOptions(depth=depth, split_step=step))
    gain, tail = rg.solve(0, end, budget, depth)
    ref_gain, _ = _reference_rg(model, WalkSpace(problem), [0], 0, end, budget, depth, step, _cached_f(model))
    assert gain == pytest.approx(ref_gain, rel=1e-9, abs=1e-9)
    assert model.f([0, *tail]) - model.f([0]) == pytest.approx(gain, rel=1e-9)


@pytest.mark.parametrize("end,budget,step", [(0, 11.0, 5.0), (1, 11.0, 3.0)])
def test_rg_tries_every_split_and_gives_the_second_half_what_the_first_left(area_two, end, budget, step, monkeypatch):
    """RG(s, t, B, X, 2) on area_two's mixed edge lengths, its calls to the halves spied on: for
    each middle vertex v, the first halves get the splits C(s -> v), + step, + 2 step, ... and
    last the off-grid B - C(v -> t); each new first half P1 is followed by the second half with the
    budget P1 left, B - C(P1) (not B - B1: a first half may spend less than its split)."""
    model = RewardModel.for_world(area_two, "paper")
    problem = Problem(model, 0, end, budget)
    rg = _RecursiveGreedy(problem, RGOptions(depth=2, split_step=step))
    calls = []
    solve = rg.solve

    def spy(s, t, b, depth):
        got = solve(s, t, b, depth)
        calls.append(((s, t, depth), b, got))
        return got

    monkeypatch.setattr(rg, "solve", spy)  # at depth 1 RG calls no half: every call is the top level's
    rg.solve_feasible(0, end, budget, 2)
    d, cost, log = rg.dist, model.world.check_path, iter(calls)
    off_grid = spent_less = 0
    for v in rg.middles(0, end, budget):
        lo, hi = d[0, v], budget - d[v, end]
        splits = list(np.arange(lo, hi + 1e-9, step))
        if splits[-1] < hi - 1e-9:
            splits.append(hi)
            off_grid += 1
        tried = set()
        for b1 in splits:
            key, b, first = next(log)
            assert key == (0, v, 1) and b == pytest.approx(b1, abs=1e-9)
            if first is None or first[1] in tried:
                continue
            tried.add(first[1])
            key, b, _ = next(log)
            left = budget - cost([0, *first[1]])
            assert key == (v, end, 1) and b == pytest.approx(left, abs=1e-9)
            spent_less += left > budget - b1 + 0.1
    assert next(log, None) is None
    assert off_grid > 0 and spent_less > 0, (off_grid, spent_less)


def test_rg_depth_zero_is_the_shortest_path_and_depth_never_hurts(model):
    problem = Problem(model, 0, 26, 30.0)
    shortest = run_planner("rg", problem, np.random.default_rng(0), RGOptions(depth=0))
    assert shortest.path == model.world.shortest_path(0, 26)
    mis = [run_planner("rg", problem, np.random.default_rng(0), RGOptions(depth=d)).mi for d in (0, 1, 2)]
    assert mis[0] < mis[1] <= mis[2]


def test_rg_and_ga_refuse_bad_options(model):
    problem = Problem(model, 0, 0, 20.0)
    with pytest.raises(UserError, match="split-step"):
        run_planner("rg", problem, np.random.default_rng(0), RGOptions(split_step=0.0))
    with pytest.raises(UserError, match="population"):
        run_planner("ga", problem, np.random.default_rng(0), GAOptions(population=1))


# ------------------------------------------------------------------------------ greedy


@pytest.mark.parametrize("end", [0, 26])
def test_steiner_route_visits_every_stop_in_the_best_order(model, end):
    problem = Problem(model, 0, end, 200.0)
    space = WalkSpace(problem)
    router = SteinerRouter(space, 0, end, np.random.default_rng(0), 10)
    rng = np.random.default_rng(1)
    for _ in range(4):
        stops = frozenset(int(v) for v in rng.choice([v for v in range(27) if v not in (0, 26)], 5, replace=False))
        walk, cost = router.route(stops)
        assert walk[0] == 0 and walk[-1] == end and stops <= set(walk) and end not in walk[1:-1]
        assert cost == pytest.approx(model.world.check_path(walk))
        exact = min(space.dist[0, p[0]] + sum(space.dist[a, b] for a, b in zip(p[:-1], p[1:])) + space.dist[p[-1], end]
                    for p in itertools.permutations(sorted(stops)))
        assert cost == pytest.approx(exact)  # Held-Karp, checked against every permutation
    # above EXACT_MAX stops networkx's annealing orders them: still a valid walk through all of them
    stops = frozenset(range(1, 13))
    walk, cost = router.route(stops)
    assert walk[0] == 0 and walk[-1] == end and stops <= set(walk) and end not in walk[1:-1] and router.solves > 0


def test_greedy_grows_monotonically_within_budget(model):
    res = run_planner("greedy", Problem(model, 0, 26, 30.0), np.random.default_rng(0))
    assert res.extra["stops"] and set(res.extra["stops"]) <= set(res.path)
    assert res.mi > model.f(model.world.shortest_path(0, 26))


def _reference_greedy(problem, router):
    """Wei et al.'s greedy written out plainly: each round, of the vertices off the route whose
    route fits the budget and gains, the first of the best gain / added cost joins the stops."""
    model, budget = problem.model, problem.budget + 1e-9
    stops: frozenset[int] = frozenset()
    walk, cost = router.route(stops)
    f, rounds = model.f(walk), []
    while True:
        scored = []
        for v in range(problem.world.n_vertices):
            if v in (problem.start, problem.end) or v in stops or v in walk:
                continue
            w2, c2 = router.route(stops | {v})
            if c2 > budget:
                continue
            gain, added = model.f(w2) - f, c2 - cost
            if gain > 0:
                scored.append((gain / added if added > 1e-9 else np.inf, v, w2, c2))
        if not scored:
            return walk, sorted(stops), rounds
        _, v, walk, cost = max(scored, key=lambda s: s[0])
        f = model.f(walk)
        stops = stops | {v}
        rounds.append(f)


@pytest.mark.parametrize("world,end,budget", [("area_one", 26, 30.0), ("area_one", 0, 24.0), ("area_two", 0, 40.0)])
def test_greedy_equals_the_plain_greedy(world, end, budget, request):
    """The planner's stops, walk and rounds are those of the plain greedy (argmax of marginal MI per
    metre added, the planner's own router and f_D) on both worlds, area_two's mixed edge lengths
    included; it runs more than one round, and its progress rises with each round."""
    model = RewardModel.for_world(request.getfixturevalue(world), "paper")
    problem = Problem(model, 0, end, budget)
    router = SteinerRouter(WalkSpace(problem), 0, end, np.random.default_rng(0), 10)
    walk, stops, rounds = _reference_greedy(problem, router)
    seen: list[tuple[int, float]] = []
    res = run_planner("greedy", problem, np.random.default_rng(0), make_options("greedy"),
                      lambda done, _, info: seen.append((done, info["best_mi"])))
    assert res.path == walk and res.extra["stops"] == stops and len(stops) <= 9  # (Held-Karp: exact routes)
    assert len(rounds) >= 2 and [d for d, _ in seen] == list(range(1, len(rounds) + 1))
    assert [m for _, m in seen] == pytest.approx(rounds, rel=1e-12)
    assert all(a < b for a, b in zip(rounds, rounds[1:])) and res.mi == pytest.approx(rounds[-1], rel=1e-12)


# ------------------------------------------------------------------------------ genetic algorithm


def test_ga_operators_keep_walks_valid_and_elitism_keeps_the_best(model):
    problem = Problem(model, 0, 26, 30.0)
    ga = _GA(problem, np.random.default_rng(0), GAOptions(generations=15))
    pop = [ga.random_walk() for _ in range(30)]
    for p1, p2 in zip(pop[:-1], pop[1:]):
        for child in (ga.crossover(p1, p2), ga.mutate(p1)):
            check_answer(problem, list(child))
    crossed = [ga.crossover(p1, p2) for p1, p2 in zip(pop[:-1], pop[1:])]
    assert sum(c not in pop for c in crossed) >= 5  # crossover does make new walks
    _, best, history = ga.run(None)
    assert all(b >= a for a, b in zip(history[:-1], history[1:]))
    assert best == max(history)


def _ga_population(model, size: int, **opts):
    """A GA on area_one <0, 26, 30 m> and a random population of ``size`` walks with their fitness."""
    ga = _GA(Problem(model, 0, 26, 30.0), np.random.default_rng(0), GAOptions(population=size, **opts))
    pop = [ga.random_walk() for _ in range(size)]
    return ga, pop, np.array([ga.score(w) for w in pop])


def test_ga_tournament_returns_the_best_walk_it_draws(model):
    """select(): a tournament of the whole population returns its best walk, whatever the draws;
    a tournament of the default k = 10 walks returns the best of the k that the generator draws
    (replayed here), so a tournament of one walk, or one that keeps the worst, is caught."""
    ga, pop, fit = _ga_population(model, 20, tournament=20)
    assert np.sum(fit == fit.max()) == 1 and len(set(fit.tolist())) > 10  # one best, and the walks differ
    for seed in range(5):
        ga.rng = np.random.default_rng(seed)
        assert ga.select(pop, fit) == pop[int(np.argmax(fit))]
    ga, pop, fit = _ga_population(model, 20)
    won = []
    for seed in range(30):
        ga.rng = np.random.default_rng(seed)
        idx = np.random.default_rng(seed).choice(20, size=10, replace=False)
        got = ga.select(pop, fit)
        assert got == pop[int(idx[np.argmax(fit[idx])])]
        assert ga.score(got) == fit[idx].max() > fit[idx].min()
        won.append(got)
    assert len(set(won)) > 3  # not one walk every time: the draws decide


def test_ga_elitism_carries_the_best_walks_unchanged(model, monkeypatch):
    """Each generation starts with the ``elite`` best walks of the last one, in order of fitness:
    with crossover and mutation stubbed to return the shortest walk, the second generation is the
    two best of the first, then only shortest walks, and the best fitness never falls."""
    ga = _GA(Problem(model, 0, 26, 30.0), np.random.default_rng(1), GAOptions(population=10, generations=3, elite=2))
    shortest = tuple(model.world.shortest_path(0, 26))
    monkeypatch.setattr(ga, "crossover", lambda p1, p2: shortest)
    monkeypatch.setattr(ga, "mutate", lambda p: shortest)
    seen: list[list[tuple[int, ...]]] = []  # the population each tournament draws from
    select = ga.select

    def spy(pop, fit):
        seen.append(pop)
        return select(pop, fit)

    monkeypatch.setattr(ga, "select", spy)
    _, best, history = ga.run(None)
    first, second = seen[0], seen[-1]  # what generations 2 and 3 were bred from
    assert first is not second and len(first) == len(second) == 10
    top = sorted(first, key=ga.score, reverse=True)[:2]
    assert ga.score(top[1]) > ga.score(shortest)
    assert second == top + [shortest] * 8
    assert history == [max(ga.score(w) for w in first)] * 3 == [best] * 3


def test_ga_fills_seventy_percent_of_the_places_with_offspring(model, monkeypatch):
    """A non-elite place is an offspring (crossover) with probability offspring_ratio = 0.7, else a
    mutant: over 10 bred generations of 50 (480 places past the elites) the crossovers are 336
    +- 4 binomial standard deviations of 10 (an inverted ratio: 144), and every place is one or
    the other."""
    ga = _GA(Problem(model, 0, 26, 30.0), np.random.default_rng(2), GAOptions(population=50, generations=11))
    made = {"crossover": 0, "mutate": 0}

    def count(kind):
        def op(p, *_):
            made[kind] += 1
            return p
        return op

    monkeypatch.setattr(ga, "crossover", count("crossover"))
    monkeypatch.setattr(ga, "mutate", count("mutate"))
    ga.run(None)
    assert made["crossover"] + made["mutate"] == 10 * 48
    assert 296 <= made["crossover"] <= 376, made


def test_ga_crossover_takes_the_first_child_when_it_fits(model):
    """crossover(p1, p2), its draws replayed: a copy of p1 with probability 1 - crossover_p (or when
    the parents share no inner vertex); else, at a common inner vertex p1[i] = p2[j], the child
    p1[:i] + p2[j:] when it fits the budget, else p2[:j] + p1[i:] when that fits, else p1."""
    ga, pop, _ = _ga_population(model, 40)
    cost, budget = model.world.check_path, 30.0 + 1e-9
    taken = {"first": 0, "second": 0, "copy": 0}
    for k, (p1, p2) in enumerate(itertools.combinations(pop, 2)):
        if k >= 300:
            break
        ga.rng = np.random.default_rng(k)
        got = ga.crossover(p1, p2)
        r = np.random.default_rng(k)
        common = sorted(set(p1[1:-1]) & set(p2[1:-1]))
        if r.random() >= 0.9 or not common:
            assert got == p1
            continue
        c = common[r.integers(len(common))]
        i = int(r.choice([n for n in range(1, len(p1) - 1) if p1[n] == c]))
        j = int(r.choice([n for n in range(1, len(p2) - 1) if p2[n] == c]))
        first, second = p1[:i] + p2[j:], p2[:j] + p1[i:]
        want = first if cost(list(first)) <= budget else second if cost(list(second)) <= budget else p1
        assert got == want
        if first != second and first != p1:
            taken["first" if want == first else "second" if want == second else "copy"] += 1
    # both branches are met (the copy never: the children's costs add up to the parents', at most 2 B)
    assert taken["first"] >= 5 and taken["second"] >= 5 and taken["copy"] == 0, taken


@pytest.mark.parametrize("name,extra", [("ga", ["--generations", "5", "--population", "20"]),
                                        ("rg", ["--depth", "1"]), ("greedy", [])])
def test_plan_cli_runs_every_baseline(capsys, name, extra):
    import json

    from robot_ipp.cli import main

    assert main(["plan", "--world", "area_one", "--start", "0", "--end", "26", "--budget", "25", "--planner", name,
                 "--json", "--quiet", "--kernel", "paper", *extra]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["planner"] == name and plan["path"][0] == 0 and plan["path"][-1] == 26 and plan["cost"] <= 25 + 1e-9
    assert {"mi", "cost", "wall_s", "seed", "episodes"} <= set(plan)


@pytest.mark.parametrize("argv,message", [(["--planner", "rg", "--split-step", "0"], "--split-step > 0"),
                                          (["--planner", "rg", "--split-step", "inf"], "a finite --split-step > 0 m"),
                                          (["--planner", "rg", "--split-step", "1e-9"],
                                           "at most 10000 splits (at least 0.0025 m here), got 1e-09"),
                                          (["--planner", "rg", "--depth", "1000"], "--depth from 0 to 6 (the paper: 2"),
                                          (["--planner", "rg", "--depth", "-1"], "--depth from 0 to 6"),
                                          (["--planner", "ga", "--population", "1"], "--population >= 2"),
                                          (["--planner", "greedy", "--budget", "5"], "no path from 0 to 26")])
def test_plan_cli_baseline_bad_input(capsys, argv, message):
    from robot_ipp.cli import main

    base = ["plan", "--world", "area_one", "--start", "0", "--end", "26", "--budget", "25", "--quiet"]
    assert main(base + argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


# ------------------------------------------------------------------------------ local search (RL polish)


def test_mutation_keeps_walks_valid_and_changes_them(model):
    """Every mutant is a valid answer (v_s -> v_t within B, v_t only at its end); most differ."""
    problem = Problem(model, 0, 26, 30.0)
    space, rng = WalkSpace(problem), np.random.default_rng(0)
    walk = tuple(space.random_walk(0, 26, 30.0, rng))
    mutants = [space.mutate(walk, 30.0, rng) for _ in range(200)]
    for m in mutants:
        check_answer(problem, list(m))
    assert sum(m != walk for m in mutants) > 100 and len(set(mutants)) > 20


@pytest.mark.parametrize("end,budget", [(0, 22.0), (26, 25.0)])
def test_shift_keeps_walks_valid_and_cuts_one_part_to_spend_in_another(model, end, budget):
    """Every shifted walk is a valid answer; many differ from the walk and from each other; and the
    move is a cut to the shortest leg followed by the GA's mutation of the shorter walk (replayed
    with the same draws): the cut never lengthens the walk, so the detour has what it saved."""
    problem = Problem(model, 0, end, budget)
    space, rng = WalkSpace(problem), np.random.default_rng(0)
    walk = tuple(space.random_walk(0, end, budget, rng))  # spends the budget: mutate alone cannot lengthen a part
    cost = model.world.check_path
    shifted, whole = [], 0
    for k in range(200):
        got = space.shift(walk, budget, np.random.default_rng(k))
        check_answer(problem, list(got))
        replay = np.random.default_rng(k)
        i, j = sorted(int(x) for x in replay.choice(len(walk), size=2, replace=False))
        cut = walk[:i] + tuple(space.leg(walk[i], walk[j])) + walk[j + 1:]
        assert cost(list(cut)) <= cost(list(walk)) + 1e-9
        assert got == (walk if len(cut) < 2 else space.mutate(cut, budget, replay))
        shifted.append(got)
        whole += len(cut) < 2  # a tour cut from end to end leaves [v_s]: the walk itself
    assert sum(m != walk for m in shifted) > 100 and len(set(shifted)) > 20
    assert (whole > 0) == (end == 0)


def test_shift_reaches_the_optimum_from_more_starts_than_the_mutation_alone(model, optima):
    """On area_one <0, 26, 25 m> (brute-force optimum known), 60-trial climbs from 40 random
    full-budget walks: with half the trials shifts (``shift=0.5``) more of them end at the optimum
    than with the GA's mutation alone (measured: 11 against 7)."""
    from robot_ipp.planners.local_search import ClimbRule, hill_climb

    problem, best = Problem(model, 0, 26, 25.0), optima[(26, 25.0)].mi
    space = WalkSpace(problem)
    starts = [space.random_walk(0, 26, 25.0, np.random.default_rng(100 + k)) for k in range(40)]
    reached = {shift: sum(hill_climb(problem, w, np.random.default_rng(k), 60, rule=ClimbRule(shift=shift)).mi >= best - 1e-9
                          for k, w in enumerate(starts)) for shift in (0.0, 0.5)}
    assert reached[0.5] >= reached[0.0] + 2 and reached[0.5] < 40, reached


@pytest.mark.parametrize("shift", [0.0, 0.5])
@pytest.mark.parametrize("end,budget", [(0, 22.0), (26, 25.0)])
def test_hill_climb_never_falls_stays_valid_and_stays_below_the_optimum(model, optima, end, budget, shift):
    from robot_ipp.planners.local_search import ClimbRule, hill_climb

    problem = Problem(model, 0, end, budget)
    start = WalkSpace(problem).random_walk(0, end, 0.8 * budget, np.random.default_rng(1))  # slack left to use
    climb = hill_climb(problem, start, np.random.default_rng(2), 400, rule=ClimbRule(shift=shift))
    check_answer(problem, climb.path)
    assert climb.mi == pytest.approx(model.f_direct(climb.path), rel=1e-9)
    f = [model.f(start)] + [s[1] for s in climb.steps]
    assert all(b > a for a, b in zip(f, f[1:])) and climb.mi == f[-1] and len(climb.steps) >= 1
    assert climb.mi <= optima[(end, budget)].mi + 1e-9
    assert hill_climb(problem, start, np.random.default_rng(2), 400, rule=ClimbRule(shift=shift)) == climb  # seeded
    assert hill_climb(problem, start, np.random.default_rng(2), 0, rule=ClimbRule(shift=shift)) == (list(start), model.f(start), [])
    last, seen = climb.steps[-1][0], []  # a stop before the last step's trial: the climb of that many trials
    stopped = hill_climb(problem, start, np.random.default_rng(2), 400, lambda t, f: seen.append((t, f)) or t == last,
                         rule=ClimbRule(shift=shift))
    assert stopped == hill_climb(problem, start, np.random.default_rng(2), last, rule=ClimbRule(shift=shift)) != climb
    assert [t for t, _ in seen] == list(range(last + 1))  # asked before each trial, told the best so far
    assert [f for _, f in seen] == [hill_climb(problem, start, np.random.default_rng(2), t, rule=ClimbRule(shift=shift)).mi
                                    for t in range(last + 1)]


def test_hill_climb_without_shift_draws_as_the_mutation_alone(model):
    """shift=0 makes no draw of its own: the climb is trial after trial of ``WalkSpace.mutate``
    (written out here), so the climbs kept from before the shift existed replay as they ran; a
    shift of 1 makes every trial a shift."""
    from robot_ipp.planners.local_search import ClimbRule, hill_climb

    problem = Problem(model, 0, 26, 25.0)
    space = WalkSpace(problem)
    start = tuple(space.random_walk(0, 26, 25.0, np.random.default_rng(3)))
    for shift, move in ((0.0, space.mutate), (1.0, None)):
        rng, best, f_best, seen = np.random.default_rng(5), start, model.f(list(start)), {start}
        for _ in range(150):
            if move is None:
                assert rng.random() < 1.0
                cand = space.shift(best, 25.0, rng)
            else:
                cand = move(best, 25.0, rng)
            if cand not in seen:
                seen.add(cand)
                if model.f(list(cand)) > f_best:
                    best, f_best = cand, model.f(list(cand))
        assert hill_climb(problem, list(start), np.random.default_rng(5), 150, rule=ClimbRule(shift=shift)).path == list(best)


def _recording(model):
    """The reward model, and the list of every walk its f_D is asked for (in order)."""
    from types import SimpleNamespace

    asked: list[tuple[int, ...]] = []
    return SimpleNamespace(world=model.world, f=lambda walk: asked.append(tuple(walk)) or model.f(walk)), asked


def test_a_fresh_detour_prefers_vertices_the_rest_of_the_walk_leaves_unvisited(model):
    """``mutate(fresh=True)``: the same sub-walk as the GA's mutation (replayed draws), its detour the
    random walk that counts the rest of the walk as visited; each step of that detour (checked by
    hand, feasibility recomputed from the edge lengths) goes to a vertex neither the rest of the walk
    nor the detour has visited whenever a feasible one exists. Over 200 draws on a full-budget walk,
    the GA's detours pass 52 vertices of the rest of the walk and the fresh ones 4."""
    problem = Problem(model, 0, 26, 25.0)
    space, world = WalkSpace(problem), model.world
    walk = tuple(space.random_walk(0, 26, 25.0, np.random.default_rng(0)))
    revisits = {False: 0, True: 0}
    for k in range(200):
        for fresh in (False, True):
            got = space.mutate(walk, 25.0, np.random.default_rng(k), fresh)
            check_answer(problem, list(got))
            replay = np.random.default_rng(k)
            i, j = sorted(int(x) for x in replay.choice(len(walk), size=2, replace=False))
            rest = {*walk[:i], *walk[j + 1:]}
            left = 25.0 - (world.check_path(list(walk)) - world.check_path(list(walk[i:j + 1])))
            detour = space.random_walk(walk[i], walk[j], left, replay, rest if fresh else ())
            assert got == (walk if detour is None else walk[:i] + tuple(detour) + walk[j + 1:])
            if detour is None:
                continue
            revisits[fresh] += sum(v in rest for v in detour[1:-1])
            if fresh:  # the step rule, by hand
                budget, seen = left + BUDGET_EPS, {*rest, detour[0]}
                for u, a in zip(detour[:-1], detour[1:]):
                    feasible = [b for b in world.neighbours[u] if b != walk[j] and b != 26 and
                                world.edge_length[(u, b)] + space.dist[b, walk[j]] <= budget]
                    if any(b not in seen for b in feasible):
                        assert a not in seen, (u, a)
                    budget -= world.edge_length[(u, a)]
                    seen.add(a)
    assert revisits == {False: 52, True: 4}


def test_a_distinct_climb_scores_a_new_walk_every_trial(model):
    """``ClimbRule(distinct=True)``: f_D is asked for the start and then once per trial, never twice
    for a walk, until a trial's ``REDRAWS`` draws are all walks scored before (near a local optimum,
    late in a long climb). The classic climb spends trials on mutants scored before: of 100 trials
    it scores 42 walks, of 300 80 (distinct: 100 and 248)."""
    from robot_ipp.planners.local_search import ClimbRule, hill_climb

    recording, asked = _recording(model)
    problem = Problem(recording, 0, 26, 25.0)
    start = WalkSpace(problem).random_walk(0, 26, 25.0, np.random.default_rng(3))
    scored = {}
    for rule in (ClimbRule(), ClimbRule(distinct=True)):
        for trials in (100, 300):
            asked.clear()
            climb = hill_climb(problem, start, np.random.default_rng(4), trials, rule=rule)
            assert len(set(asked)) == len(asked) and asked[0] == tuple(start)
            assert climb.mi == max(model.f(list(w)) for w in asked) and tuple(climb.path) in asked
            scored[rule.distinct, trials] = len(asked) - 1
    assert scored == {(False, 100): 42, (False, 300): 80, (True, 100): 100, (True, 300): 248}


def test_a_distinct_climb_stops_scoring_when_its_neighbourhood_is_used_up(model):
    """Where few walks fit (area_one <0, 1, 12.5 m>: 12, brute force's count), a distinct climb
    from the edge scores more of them in 20 trials than the classic climb (7 against 5), then has
    scored every mutant its walk has: each further trial spends its ``REDRAWS`` draws unscored, so
    200 trials score no more than 20 did, and the climb returns. Its answer is at most the optimum."""
    from robot_ipp.planners.local_search import ClimbRule, hill_climb

    recording, asked = _recording(model)
    problem = Problem(recording, 0, 1, 12.5)
    complete = run_planner("brute", Problem(model, 0, 1, 12.5), np.random.default_rng(0))
    scored = {}
    for rule in (ClimbRule(), ClimbRule(distinct=True)):
        for trials in (20, 200):
            asked.clear()
            climb = hill_climb(problem, [0, 1], np.random.default_rng(0), trials, rule=rule)
            scored[rule.distinct, trials] = len(asked)
            assert len(set(asked)) == len(asked) and climb.mi <= complete.mi * (1 + 1e-12)
    assert complete.extra["walks"] == 12
    assert scored == {(False, 20): 5, (False, 200): 7, (True, 20): 7, (True, 200): 7}


@pytest.mark.parametrize("fresh_distinct", [False, True])
def test_an_annealing_climb_takes_worse_walks_and_answers_the_best_it_scored(model, fresh_distinct):
    """``ClimbRule(anneal=T)``, written out here (alone, and with fresh detours and distinct trials
    as the RL defaults climb): a mutant of the current walk that is worse by delta is taken with
    probability exp(delta / T_t), T_t = T (1 - t / trials), one draw made for it; a distinct trial
    first draws again, up to ``REDRAWS`` times, while its mutant was scored before; the answer and
    the steps are of the best walk scored. The current walk does fall below the best."""
    from robot_ipp.planners.local_search import REDRAWS, ClimbRule, hill_climb

    problem = Problem(model, 0, 26, 25.0)
    space = WalkSpace(problem)
    start = tuple(space.random_walk(0, 26, 25.0, np.random.default_rng(3)))
    rule, trials = ClimbRule(fresh=fresh_distinct, distinct=fresh_distinct, anneal=0.2), 200
    rng, cur, best, seen = np.random.default_rng(6), start, start, {start: model.f(list(start))}
    steps, fell = [], 0
    for t in range(trials):
        for _ in range(REDRAWS if fresh_distinct else 1):
            cand = space.mutate(cur, 25.0, rng, fresh_distinct)
            if cand not in seen:
                break
        if cand in seen:
            continue
        f = seen[cand] = model.f(list(cand))
        if f > seen[cur] or rng.random() < np.exp((f - seen[cur]) / (0.2 * (1 - t / trials))):
            cur = cand
        fell += seen[cur] < seen[best]
        if f > seen[best]:
            best = cand
            steps.append((t, f))
    climb = hill_climb(problem, list(start), np.random.default_rng(6), trials, rule=rule)
    assert (climb.path, climb.mi, climb.steps) == (list(best), seen[best], steps)
    assert fell > 10 and climb.mi >= seen[start]


@pytest.mark.parametrize("end,budget", [(0, 22.0), (26, 25.0)])
def test_the_rl_defaults_climb_never_falls_stays_valid_and_stays_below_the_optimum(model, optima, end, budget):
    """The RL defaults' rule (``RLOptions().climb_rule()``): a valid answer, its f_D the walk's,
    never below the start, never above the brute-force optimum, its steps strictly rising, and the
    same climb for the same generator. (A stopped annealing climb is not a shorter climb: T falls over
    the trials, so the stop's check above is the classic rule's alone.)"""
    from robot_ipp.planners.local_search import hill_climb
    from robot_ipp.planners.rl import RLOptions

    problem, rule = Problem(model, 0, end, budget), RLOptions().climb_rule()
    start = WalkSpace(problem).random_walk(0, end, 0.8 * budget, np.random.default_rng(1))
    climb = hill_climb(problem, start, np.random.default_rng(2), 400, rule=rule)
    check_answer(problem, climb.path)
    assert climb.mi == pytest.approx(model.f_direct(climb.path), rel=1e-9)
    f = [model.f(start)] + [s[1] for s in climb.steps]
    assert all(b > a for a, b in zip(f, f[1:])) and climb.mi == f[-1] and len(climb.steps) >= 1
    assert climb.mi <= optima[(end, budget)].mi + 1e-9
    assert hill_climb(problem, start, np.random.default_rng(2), 400, rule=rule) == climb


def test_the_climbs_rule_reaches_the_optimum_from_more_starts(model, optima):
    """On area_one <0, 26, 25 m> (brute-force optimum known), 60-trial climbs from 40 random
    full-budget walks, the same generators: the RL defaults' rule (fresh detours, distinct trials,
    annealing from 0.05 nats) ends at the optimum from 23, fresh detours alone 10, distinct trials
    alone 15, the classic climb 7 (measured)."""
    from robot_ipp.planners.local_search import ClimbRule, hill_climb

    problem, best = Problem(model, 0, 26, 25.0), optima[(26, 25.0)].mi
    space = WalkSpace(problem)
    starts = [space.random_walk(0, 26, 25.0, np.random.default_rng(100 + k)) for k in range(40)]
    reached = {rule: sum(hill_climb(problem, w, np.random.default_rng(k), 60, rule=rule).mi >= best - 1e-9
                         for k, w in enumerate(starts))
               for rule in (ClimbRule(), ClimbRule(fresh=True), ClimbRule(distinct=True),
                            ClimbRule(fresh=True, distinct=True, anneal=0.05))}
    assert list(reached.values()) == [7, 10, 15, 23]


CUT_WORLDS = {  # v_t cuts the graph: every walk from one side to the other would pass it
    "bowtie": {"vertices": [[1.0, 1.0], [1.0, 3.0], [2.0, 2.0], [3.0, 1.0], [3.0, 3.0]],
               "edges": [[0, 1], [0, 2], [1, 2], [2, 3], [2, 4], [3, 4]]},
    "two_vertices": {"vertices": [[1.0, 1.0], [3.0, 1.0]], "edges": [[0, 1]]},
}


@pytest.mark.parametrize("name", ["greedy", "rg", "ga", "brute"])
@pytest.mark.parametrize("world,start,end,budget", [("bowtie", 2, 2, 8.0), ("bowtie", 2, 2, 12.0), ("bowtie", 0, 2, 9.0),
                                                    ("bowtie", 3, 2, 6.0), ("two_vertices", 0, 0, 10.0)])
def test_baselines_are_valid_where_the_terminal_cuts_the_graph(tmp_path, name, world, start, end, budget):
    """A terminal that is a cut vertex (a doorway between two rooms, say): the baselines return
    valid answers within budget, at most the brute-force optimum (greedy and RG used to crash, or
    to return a walk through v_t, on such worlds; the shipped ones have no cut vertex)."""
    from tests.conftest import small_spec, write_world

    folder = write_world(tmp_path / world, small_spec(name=world, **CUT_WORLDS[world]))
    model = RewardModel.for_world(load_world(folder), "paper")
    problem = Problem(model, start, end, budget)
    fast = {"ga": {"generations": 5, "population": 20}}.get(name, {})
    res = run_planner(name, problem, np.random.default_rng(0), make_options(name, **fast))
    assert res.cost == pytest.approx(check_answer(problem, res.path))
    best = run_planner("brute", problem, np.random.default_rng(0), make_options("brute"))
    assert res.mi <= best.mi * (1 + 1e-9) and res.mi == pytest.approx(model.f(res.path), rel=1e-12)


def test_check_answer_rejects_each_kind_of_invalid_walk(model):
    """check_answer against walks written out by hand on area_one (0-1, 0-2, 1-3, 2-3 are edges of
    2.5 m): v_t at any inner position (the second vertex too), a wrong start or end, a step that is
    no edge, a walk over the budget; a walk spending the budget exactly (or within BUDGET_EPS) passes."""
    from robot_ipp.env import BUDGET_EPS

    problem = Problem(model, 1, 0, 12.5)
    assert check_answer(problem, [1, 3, 2, 0]) == pytest.approx(7.5)
    assert check_answer(problem, [1, 3, 2, 3, 1, 0]) == pytest.approx(12.5)
    for bad, message in (([1, 0, 1, 0], "passes v_t"), ([1, 0, 2, 0], "passes v_t"), ([1, 3, 1, 0, 1, 0], "passes v_t"),
                         ([3, 1, 0], "does not run 1 -> 0"), ([1, 3, 2], "does not run 1 -> 0"), ([], "does not run")):
        with pytest.raises(AssertionError, match=message):
            check_answer(problem, bad)
    with pytest.raises(UserError, match="not an edge"):
        check_answer(problem, [1, 2, 0])
    with pytest.raises(AssertionError, match="over the budget"):
        check_answer(Problem(model, 1, 0, 12.5 - 10 * BUDGET_EPS), [1, 3, 2, 3, 1, 0])
    assert check_answer(Problem(model, 1, 0, 12.5 - BUDGET_EPS / 2), [1, 3, 2, 3, 1, 0]) == pytest.approx(12.5)


def test_options_given_override_the_registry_defaults_and_none_is_not_given():
    """make_options: a value given wins over the registry entry's own defaults (rl-naive's
    exploration), None means the default; check_options_apply names only the options given (not
    None) that the planner lacks."""
    from robot_ipp.planners import check_options_apply

    assert make_options("rl-naive").exploration == "naive"
    assert make_options("rl-naive", exploration="constrained").exploration == "constrained"
    assert make_options("ga", generations=None) == make_options("ga")
    check_options_apply("greedy", {"episodes": None, "generations": None, "depth": None})
    with pytest.raises(UserError, match=r"^--episodes \(rl, rl-naive\) is not an option of the greedy planner; drop it$"):
        check_options_apply("greedy", {"episodes": 5, "generations": None})


def test_check_options_apply_names_every_foreign_option_by_its_flag_and_its_planners():
    """Two foreign options are named together (plural), an option's flag has dashes for its
    underscores, and an option no planner has says so."""
    from robot_ipp.planners import check_options_apply

    for given, message in (({"episodes": 5, "depth": 2},
                            "--episodes (rl, rl-naive), --depth (rg) are not options of the greedy planner; drop them"),
                           ({"init_from": "p.pt"},
                            "--init-from (rl, rl-naive, policy) is not an option of the greedy planner; drop it"),
                           ({"bogus_knob": 1}, "--bogus-knob (no planner) is not an option of the greedy planner; drop it")):
        with pytest.raises(UserError) as e:
            check_options_apply("greedy", given)
        assert str(e.value) == message
    check_options_apply("rg", {"depth": 1, "split_step": 0.5})  # its own options pass


def test_the_registry_maps_each_name_to_its_own_planner_and_options():
    from robot_ipp.planners import brute_force, genetic, greedy, policy, recursive_greedy, rl

    want = {"rl": (rl.plan_rl, rl.RLOptions), "rl-naive": (rl.plan_rl, rl.RLOptions),
            "brute": (brute_force.plan_brute, brute_force.BruteOptions),
            "rg": (recursive_greedy.plan_rg, recursive_greedy.RGOptions),
            "greedy": (greedy.plan_greedy, greedy.GreedyOptions), "ga": (genetic.plan_ga, genetic.GAOptions),
            "policy": (policy.plan_zero_shot, policy.ZeroShotOptions)}
    assert {name: spec.load() for name, spec in REGISTRY.items()} == want
    assert {name: spec.defaults for name, spec in REGISTRY.items() if spec.defaults} == {"rl-naive": {"exploration": "naive"}}
    # the two that train in episodes (a learning curve, checkpoints, a bar counting episodes)
    assert {name for name, spec in REGISTRY.items() if spec.trains} == {"rl", "rl-naive"}


def test_run_planner_hands_on_its_rng_progress_and_registry_defaults_and_checks_the_answer(model, monkeypatch):
    """run_planner calls the registered function with the caller's Generator and progress callback
    (not copies or defaults), with make_options(name) when no options are given (rl-naive's own
    default exploration included), and refuses an answer that is no valid walk of the problem."""
    from robot_ipp.planners import PlanResult, rl

    seen = []
    answer = [[0, 1, 0]]

    def fake(problem, rng, options, progress):
        seen.append((rng, options, progress))
        return PlanResult(list(answer[0]), 0.0, 5.0, 0.0)

    monkeypatch.setattr(rl, "plan_rl", fake)
    problem = Problem(model, 0, 0, 16.0)
    rng = np.random.default_rng(7)

    def progress(done, total, stats):
        pass

    assert run_planner("rl-naive", problem, rng, None, progress).path == [0, 1, 0]
    assert seen[-1][0] is rng and seen[-1][2] is progress
    assert seen[-1][1] == make_options("rl-naive") and seen[-1][1].exploration == "naive"
    given = make_options("rl", episodes=3)
    run_planner("rl", problem, rng, given)
    assert seen[-1][1] is given and seen[-1][2] is None
    for bad, message in (([0, 1], "does not run 0 -> 0"), ([0, 1, 0, 1, 0], "passes v_t"),
                         ([0, 1, 3, 1, 3, 1, 3, 1, 0], "over the budget")):
        answer[0] = bad
        with pytest.raises(AssertionError, match=message):
            run_planner("rl", problem, rng, given)


def test_a_problem_is_checked_when_it_is_made(model):
    """Problem refuses, in one line, vertices not in the world, a negative budget, and a budget
    below the shortest walk from start to end."""
    for args, message in (((0, 99, 20.0), "end vertex 99 is not in world area_one"),
                          ((-1, 0, 20.0), "start vertex -1 is not in world"),
                          ((0, 0, -1.0), "budget must be a non-negative distance"),
                          ((0, 26, 5.0), "no path from 0 to 26 within 5 m")):
        with pytest.raises(UserError, match=message):
            Problem(model, *args)


def test_random_walk_fits_a_budget_of_exactly_the_shortest_walk(tmp_path):
    """A budget equal to the shortest walk's length leaves room for that walk alone, also where
    subtracting its steps one by one rounds below the last step (0.1 + 0.9 + 1.4 m along a line:
    2.4 - 0.1 - 0.9 < 1.4 in floating point): BUDGET_EPS absorbs it."""
    from tests.conftest import small_spec, write_world

    folder = write_world(tmp_path / "line", small_spec(name="line", vertices=[[0.6, 1.0], [0.7, 1.0], [1.6, 1.0], [3.0, 1.0]],
                                                       edges=[[0, 1], [1, 2], [2, 3]]))
    model = RewardModel.for_world(load_world(folder), "paper")
    w = model.world
    el = w.edge_length
    assert w.shortest[0, 3] - el[(0, 1)] - el[(1, 2)] < el[(2, 3)]  # the rounding this is about
    problem = Problem(model, 0, 3, float(w.shortest[0, 3]))
    space = WalkSpace(problem)
    assert space.random_walk(0, 3, float(w.shortest[0, 3]), np.random.default_rng(0)) == [0, 1, 2, 3]
    assert space.problem_walk(np.random.default_rng(0)) == [0, 1, 2, 3]


@pytest.mark.parametrize("end,budget", [(26, 40.0), (0, 30.0)])
def test_random_walk_prefers_new_vertices_and_puts_off_its_goal(model, end, budget):
    """Each step of a random walk, replayed with the budget it had left: the step is feasible (v_t
    only as the goal, the goal still reachable in the walk space within what is left); it steps onto
    a visited vertex only when every feasible vertex other than the goal is visited; and it steps
    onto the goal only when nothing else is feasible: the walk ends where the budget does."""
    from robot_ipp.env import BUDGET_EPS

    world = model.world
    space = WalkSpace(Problem(model, 0, end, budget))
    revisits = 0
    for seed in range(20):
        walk = space.random_walk(0, end, budget, np.random.default_rng(seed))
        left, visited = budget + BUDGET_EPS, {walk[0]}
        for u, a in zip(walk[:-1], walk[1:]):
            feasible = [b for b in world.neighbours[u] if (b != end or b == end == walk[-1])
                        and world.edge_length[(u, b)] + space.dist[b, end] <= left]
            assert a in feasible
            others = [b for b in feasible if b != end]
            if a == end:
                assert others == [], (walk, u, others)
            elif a in visited:
                assert all(b in visited for b in others), (walk, u, others)
                revisits += 1
            left -= world.edge_length[(u, a)]
            visited.add(a)
    assert revisits > 0  # the rule was put to the test


def test_mutation_spends_what_the_replaced_part_and_the_slack_leave(model):
    """From a walk that spends its whole budget, a detour may spend as much as the sub-walk it
    replaces: many mutants differ from the walk and still spend the whole budget (a mutation given
    one edge less would leave every changed walk short of it); none exceeds it. Over many draws
    the last step (into v_t) and the first change too: the sub-walk may reach either end."""
    problem = Problem(model, 0, 26, 25.0)
    space = WalkSpace(problem)
    walk = tuple(space.random_walk(0, 26, 25.0, np.random.default_rng(0)))
    assert model.world.check_path(list(walk)) == pytest.approx(25.0)
    rng = np.random.default_rng(1)
    mutants = [space.mutate(walk, 25.0, rng) for _ in range(300)]
    costs = [check_answer(problem, list(m)) for m in mutants if m != walk]
    assert sum(c == pytest.approx(25.0) for c in costs) > 50
    assert any(m[-2] != walk[-2] for m in mutants) and any(m[1] != walk[1] for m in mutants)


def test_hill_climb_keeps_strict_gains_only():
    """On a flat f_D (every walk scores the same) no trial is a gain: the climb keeps its walk and
    records no step, however many distinct walks it tries."""
    from types import SimpleNamespace

    from robot_ipp.planners.local_search import ClimbRule, hill_climb
    from robot_ipp.world import load_world as load

    world = load("area_one")
    flat = SimpleNamespace(world=world, f=lambda walk: 1.0)
    problem = Problem(flat, 0, 26, 30.0)
    start = WalkSpace(problem).random_walk(0, 26, 30.0, np.random.default_rng(0))
    assert hill_climb(problem, start, np.random.default_rng(1), 100) == (start, 1.0, [])
    assert hill_climb(problem, start, np.random.default_rng(1), 100, rule=ClimbRule(shift=0.5)) == (start, 1.0, [])


def test_hill_climb_of_a_walk_of_one_vertex_returns_it(model):
    """A tour's walk [v_s] (v_s = v_t) has no sub-walk to mutate: the climb returns it unchanged,
    whatever the trials, rather than drawing two positions of one."""
    from robot_ipp.planners.local_search import ClimbRule, hill_climb

    problem = Problem(model, 0, 0, 10.0)
    assert hill_climb(problem, [0], np.random.default_rng(0), 50) == ([0], model.f([0]), [])
    assert hill_climb(problem, [0], np.random.default_rng(0), 50, rule=ClimbRule(shift=1.0)) == ([0], model.f([0]), [])


# ------------------------------------------------------------------------------ brute force, against a plain search


def _plain_search(problem, f):
    """The brute force written out plainly: every walk v_s -> v_t (v_t only at its end) whose steps
    each leave v_t reachable within the budget, in depth-first order over ``world.neighbours``.
    Returns (nodes: steps taken, the walks in the order found, the first walk of the largest f)."""
    world, end, budget = problem.world, problem.end, problem.budget + 1e-9
    walks, nodes = [], 0

    def dfs(walk, cost):
        nonlocal nodes
        for a in world.neighbours[walk[-1]]:
            c = cost + world.edge_length[(walk[-1], a)]
            if c + world.shortest[a, end] > budget:
                continue
            nodes += 1
            if a == end:
                walks.append(walk + [a])
            else:
                dfs(walk + [a], c)

    dfs([problem.start], 0.0)
    fs = [f(w) for w in walks]
    return nodes, walks, walks[fs.index(max(fs))]


class _CountingEvaluator:
    """A stand-in for the reward's PathEvaluator whose f is exact: the number of distinct
    vertices the walk has visited (so many walks tie, and which of them wins is exact)."""

    def __init__(self, world, start):
        from robot_ipp.reward import WalkMark

        self._mark, self.world, self.path, self.cost = WalkMark, world, [start], 0.0

    @property
    def f(self):
        return float(len(set(self.path)))

    def step(self, v):
        f0 = self.f
        self.cost += self.world.edge_length[(self.path[-1], v)]
        self.path.append(v)
        return self.f - f0

    def mark(self):
        return self._mark(len(self.path), self.cost, 0)

    def rewind(self, m):
        del self.path[m.length:]
        self.cost = m.cost


def _counting_model(world):
    """A reward model whose f_D is the number of distinct vertices of a walk (see above)."""
    from types import SimpleNamespace

    f = lambda walk: float(len(set(walk)))  # noqa: E731
    return SimpleNamespace(world=world, f=f, f_direct=f, evaluator=lambda start: _CountingEvaluator(world, start))


@pytest.mark.parametrize("end,budget", [(0, 16.0), (0, 22.0), (26, 22.0), (5, 14.0)])
def test_brute_is_the_plain_depth_first_search_and_keeps_the_first_best(area_one, model, end, budget):
    """The brute force's nodes, complete walks and optimum are those of the plain search (each
    step pruned by the shortest path to v_t, no more and no less); with an f that ties many walks
    exactly (distinct vertices visited) its answer is the first best walk in depth-first order."""
    from robot_ipp.planners.brute_force import BruteOptions, plan_brute

    problem = Problem(model, 0, end, budget)
    nodes, walks, _ = _plain_search(problem, model.f)
    res = plan_brute(problem, np.random.default_rng(0), BruteOptions())
    assert (res.extra["nodes"], res.extra["walks"], res.effort) == (nodes, len(walks), len(walks))
    assert res.mi == pytest.approx(max(model.f(w) for w in walks), rel=1e-12) and res.path in walks
    counting = Problem(_counting_model(area_one), 0, end, budget)
    nodes, walks, first_best = _plain_search(counting, counting.model.f)
    res = plan_brute(counting, np.random.default_rng(0), BruteOptions())
    assert (res.extra["nodes"], res.extra["walks"]) == (nodes, len(walks))
    assert res.path == first_best and res.mi == counting.model.f(first_best)
    assert sum(counting.model.f(w) == res.mi for w in walks) > 1  # the tie this is about


def test_brute_time_limit_counts_from_its_start_and_stops_past_it(model, monkeypatch):
    """A fake clock that reads 1000 s at the start and ticks 1 s a reading: the limit counts from
    the start (not from the clock's zero), the search stops at the first node strictly past it
    (a limit of 65 s: node 66, whose reading is 1066 s), and the wall time is the clock's from
    start to answer."""
    from robot_ipp.planners import brute_force

    for limit, stop in ((64.5, 65), (65.0, 66)):
        ticks = iter(range(1000, 10**9))
        monkeypatch.setattr(brute_force, "_now", lambda ticks=ticks: float(next(ticks)))
        res = run_planner("brute", Problem(model, 0, 26, 25.0), np.random.default_rng(0),
                          make_options("brute", time_limit=limit))
        assert res.extra["complete"] is False and res.extra["nodes"] == stop
        assert stop < res.wall_s <= stop + 2  # 1000 + stop read at the last node, one more for the wall time


def test_brute_and_greedy_fit_budgets_their_sums_round_above(tmp_path):
    """A budget equal to the shortest walk's length, where the pruning's sum (the first step plus
    the shortest path on) rounds above it (0.1 + (0.1 + 1.0) > (0.1 + 0.1) + 1.0 m along a line):
    BUDGET_EPS absorbs the rounding and the brute force finds that walk as a complete walk; so does
    it for the greedy, whose route through the far end adds up to more than the budget of 2.4 m."""
    from tests.conftest import small_spec, write_world

    folder = write_world(tmp_path / "line", small_spec(name="line", vertices=[[0.3, 1.0], [0.4, 1.0], [0.5, 1.0], [1.5, 1.0]],
                                                       edges=[[0, 1], [1, 2], [2, 3]]))
    model = RewardModel.for_world(load_world(folder), "paper")
    w = model.world
    budget = float(w.shortest[0, 3])
    assert w.edge_length[(0, 1)] + w.shortest[1, 3] > budget  # the rounding this is about
    res = run_planner("brute", Problem(model, 0, 3, budget), np.random.default_rng(0), make_options("brute"))
    assert res.path == [0, 1, 2, 3] and res.extra == {"complete": True, "walks": 1, "nodes": 3}
    # the greedy's route to the far end and back, a tour of 2.4 m, adds up to more than 2.4
    tour = [0, 1, 2, 3, 2, 1, 0]
    assert w.check_path(tour) > 2.4
    assert run_planner("greedy", Problem(model, 0, 0, 2.4), np.random.default_rng(0), make_options("greedy")).path == tour


# ------------------------------------------------------------------------------ greedy's routes, against networkx


def test_steiner_route_of_exact_max_stops_is_exact_without_annealing(model):
    """EXACT_MAX = 9 stops are still ordered exactly (Held-Karp, no annealing solve): the route's
    cost is the least over all 9! orders (every permutation scored at once), for a path and a tour."""
    from robot_ipp.planners.greedy import EXACT_MAX

    assert EXACT_MAX == 9
    stops = [1, 4, 7, 9, 12, 15, 18, 21, 24]
    perms = np.array(list(itertools.permutations(stops)))
    for end in (26, 0):
        space = WalkSpace(Problem(model, 0, end, 200.0))
        router = SteinerRouter(space, 0, end, np.random.default_rng(0), 10)
        walk, cost = router.route(frozenset(stops))
        d = space.dist
        every = d[0, perms[:, 0]] + d[perms[:, :-1], perms[:, 1:]].sum(axis=1) + d[perms[:, -1], end]
        assert router.solves == 0 and set(stops) <= set(walk) and walk[0] == 0 and walk[-1] == end
        assert cost == pytest.approx(every.min(), rel=1e-12)


SCATTER = [[2.98, 5.38], [4.01, 4.4], [3.55, 3.59], [1.46, 5.35], [1.74, 1.63], [3.92, 1.37], [0.62, 3.54], [3.72, 0.81],
           [3.63, 0.77], [2.38, 3.07], [1.75, 2.84], [1.66, 5.0], [1.57, 3.62], [2.29, 3.07], [2.52, 2.98], [2.7, 1.79]]
"""16 vertices scattered in the two-rooms plan's left room, each joined to its 3 nearest: no grid, so
networkx's annealing tours differ by move and seed (on area_one's grid they all find the same length)"""


def test_steiner_route_above_exact_max_is_the_shorter_of_networkx_annealings(tmp_path):
    """Above EXACT_MAX stops the route is the shorter of networkx's two simulated-annealing tours
    (swap and insertion moves, from its greedy tour, at the mean edge weight of the metric closure
    as temperature, ``iterations`` outer iterations, a seed drawn from the router's generator for
    each), replayed here on the metric closure (with a dummy vertex that cuts a path's cycle open
    between v_s and v_t); on some of these the two moves differ, so the shorter one is checked."""
    from tests.conftest import small_spec, write_world

    xy = np.array(SCATTER)
    edges = sorted({tuple(sorted((i, int(j)))) for i in range(16) for j in np.argsort(np.hypot(*(xy - xy[i]).T))[1:4]})
    folder = write_world(tmp_path / "scatter", small_spec(name="scatter", vertices=SCATTER, edges=[list(e) for e in edges]))
    model = RewardModel.for_world(load_world(folder), "paper")
    differ = 0
    for end, seed in ((0, 2), (0, 7), (9, 4), (3, 7), (12, 7), (6, 0)):
        space = WalkSpace(Problem(model, 0, end, 400.0))
        router = SteinerRouter(space, 0, end, np.random.default_rng(seed), 10)
        inner = [v for v in range(1, 16) if v != end]
        walk, cost = router.route(frozenset(inner))
        d, g = space.dist, nx.Graph()
        nodes = [0, *inner] + ([end] if end else [])
        g.add_weighted_edges_from((a, b, float(d[a, b])) for a, b in itertools.combinations(nodes, 2))
        temp = float(np.mean([w for _, _, w in g.edges(data="weight")]))
        if end:
            big = 10.0 * (g.size(weight="weight") + 1.0)
            g.add_weighted_edges_from(("dummy", v, 0.0 if v in (0, end) else big) for v in nodes)
        replay = np.random.default_rng(seed)
        lengths = [nx.path_weight(g, nx.approximation.simulated_annealing_tsp(
            g, "greedy", source=0, temp=temp, move=move, max_iterations=10, seed=int(replay.integers(2**31))), "weight")
            for move in ("1-1", "1-0")]
        assert walk[0] == 0 and walk[-1] == end and set(inner) <= set(walk) and end not in walk[1:-1]
        assert router.solves == 1 and cost == pytest.approx(min(lengths), rel=1e-12), (end, seed, lengths, cost)
        differ += not np.isclose(*lengths)
    assert differ >= 1  # the two moves' tours differ somewhere (in 5 of these 6 with networkx 3.6.1), or min() is untested


# ------------------------------------------------------------------------------ recursive greedy, deeper and at its limits


@pytest.mark.parametrize("world,end,budget", [("area_one", 0, 10.0), ("area_one", 5, 13.0), ("area_two", 1, 15.0)])
def test_rg_of_depth_three_equals_the_plain_recursion(world, end, budget, request):
    """At depth 3 the second half of a split is itself split after a first half that has spent
    something: each level's second half gets what its own first half left (B - C(P1) of that
    level, not of the whole walk so far), so every call of a half fits its budget; the gain is the
    plain recursion's."""
    model = RewardModel.for_world(request.getfixturevalue(world), "paper")
    problem = Problem(model, 0, end, budget)
    rg = _RecursiveGreedy(problem, RGOptions(depth=3, split_step=2.5))
    calls, solve = [], rg.solve

    def spy(s, t, b, depth):
        calls.append((depth, b - rg.dist[s, t], rg.ev.cost))
        return solve(s, t, b, depth)

    rg.solve = spy  # every level's halves: each fits its budget (B - C(P1) >= B - B1 >= C(v -> t))
    gain, tail = rg.solve(0, end, budget, 3)
    assert min(slack for _, slack, _ in calls) >= -1e-9
    assert any(d == 1 and spent > 0 for d, _, spent in calls)  # halves of a half, after a first half spent
    ref_gain, _ = _reference_rg(model, WalkSpace(problem), [0], 0, end, budget, 3, 2.5, _cached_f(model))
    assert gain == pytest.approx(ref_gain, rel=1e-9, abs=1e-9)
    assert model.f([0, *tail]) - model.f([0]) == pytest.approx(gain, rel=1e-9)


def test_rg_accepts_its_limits_and_reports_the_walks_mi(model):
    """--depth MAX_DEPTH = 6 and a split step that cuts the budget into exactly MAX_SPLITS = 10000
    splits are accepted (one more of either is refused); the progress report's best MI is the
    answer's f_D (the gain plus f_D of v_s alone)."""
    from robot_ipp.planners.recursive_greedy import MAX_DEPTH, MAX_SPLITS

    assert (MAX_DEPTH, MAX_SPLITS) == (6, 10_000)
    problem = Problem(model, 0, 0, 10.0)
    _RecursiveGreedy(problem, RGOptions(depth=6))
    _RecursiveGreedy(problem, RGOptions(split_step=0.001))  # 10 m / 0.001 m = 10000 splits
    for bad in (RGOptions(depth=7), RGOptions(split_step=0.00099)):
        with pytest.raises(UserError):
            _RecursiveGreedy(problem, bad)
    seen = []
    res = run_planner("rg", Problem(model, 0, 26, 25.0), np.random.default_rng(0), RGOptions(depth=1),
                      lambda done, total, info: seen.append((done, total, info["best_mi"])))
    assert seen == [(1, 1, pytest.approx(res.mi, rel=1e-12))] and res.mi > model.f([0]) + 1.0


def test_ga_refuses_zero_generations_and_a_population_of_one(model):
    """--generations 0 would leave no walk scored to answer, and a population of one walk has no
    pair to cross, even with a tournament of one: both refused; the smallest accepted run works."""
    problem = Problem(model, 0, 26, 30.0)
    with pytest.raises(UserError, match=r"--generations >= 1 \(got 0\)"):
        run_planner("ga", problem, np.random.default_rng(0), GAOptions(generations=0))
    with pytest.raises(UserError, match=r"--population >= 2 \(got 1\)"):
        run_planner("ga", problem, np.random.default_rng(0), GAOptions(population=1, tournament=1))
    assert run_planner("ga", problem, np.random.default_rng(0), GAOptions(generations=1, population=4, tournament=2)).extra["walks_scored"] <= 4


def test_hill_climb_of_a_walk_of_one_edge_climbs(model):
    """A walk of two vertices (v_s next to v_t) has one sub-walk, the whole walk: the climb
    replaces it by detours and keeps the gains, within the budget."""
    from robot_ipp.planners.local_search import hill_climb

    problem = Problem(model, 0, 1, 15.0)
    climb = hill_climb(problem, [0, 1], np.random.default_rng(0), 50)
    check_answer(problem, climb.path)
    assert climb.steps and climb.mi > model.f([0, 1]) + 1.0 and climb.mi == pytest.approx(model.f(climb.path), rel=1e-12)


def _capped_model(model, cap):
    """The reward model with f_D capped at ``cap`` nats: past it, no vertex gains."""
    from types import SimpleNamespace

    return SimpleNamespace(world=model.world, f=lambda walk: min(model.f(walk), cap))


def test_greedy_stops_when_no_vertex_gains(model):
    """With f_D capped at what the first round reaches, the second round's vertices all
    gain nothing: the greedy stops after one round (the plain greedy's answer), although more
    vertices fit the budget."""
    problem = Problem(model, 0, 26, 30.0)
    router = SteinerRouter(WalkSpace(problem), 0, 26, np.random.default_rng(0), 10)
    _, _, rounds = _reference_greedy(problem, router)
    capped = Problem(_capped_model(model, rounds[0]), 0, 26, 30.0)
    walk, stops, capped_rounds = _reference_greedy(capped, SteinerRouter(WalkSpace(capped), 0, 26, np.random.default_rng(0), 10))
    res = run_planner("greedy", capped, np.random.default_rng(0), make_options("greedy"))
    assert len(capped_rounds) == 1 and (res.path, res.extra["stops"]) == (walk, stops)
    assert len(rounds) > 1  # uncapped, more rounds would fit


def test_steiner_route_across_a_cut_terminal_is_infeasible(tmp_path):
    """A stop that v_t cuts off from v_s (the bowtie: every walk from 0 to 3 passes 2) has no route:
    ([], inf), without trying to join the stops; a stop on v_s's side has one."""
    from tests.conftest import small_spec, write_world

    folder = write_world(tmp_path / "bowtie", small_spec(name="bowtie", **CUT_WORLDS["bowtie"]))
    model = RewardModel.for_world(load_world(folder), "paper")
    router = SteinerRouter(WalkSpace(Problem(model, 0, 2, 20.0)), 0, 2, np.random.default_rng(0), 10)
    assert router.route(frozenset({3})) == ([], np.inf)
    assert router.route(frozenset({1, 3})) == ([], np.inf)
    walk, cost = router.route(frozenset({1}))
    assert walk == [0, 1, 2] and cost == pytest.approx(model.world.check_path(walk))


def _tie_rule_rg(problem, space, prefix, s, t, budget, depth, step):
    """RG written out for an exact f (``_counting_model``) with its rule for ties: at depth 1 the
    best detour s -> v -> t is the cheapest of the best (then the lowest v); above, the direct
    answer of one level less, replaced only by a split P1 + P2 that gains strictly more, splits
    tried in order (v ascending, budgets ascending). Returns (gain, tail) or None."""
    f, d, eps = problem.model.f, space.dist, 1e-9
    if d[s, t] > budget + eps:
        return None
    if depth == 0:
        tail = space.leg(s, t)[1:]
        return f(prefix + tail) - f(prefix), tail
    mids = [v for v in range(problem.world.n_vertices) if (v != space.end or v == t) and d[s, v] + d[v, t] <= budget + eps]
    if depth == 1:
        cands = []
        for v in mids:
            tail = space.join([s, v, t])[1:]
            cands.append((-(f(prefix + tail) - f(prefix)), float(d[s, v] + d[v, t]), v, tail))
        g, _, _, tail = min(cands, key=lambda c: c[:3])
        return -g, tail
    best = _tie_rule_rg(problem, space, prefix, s, t, budget, depth - 1, step)
    for v in mids:
        b1, b1_max = d[s, v], budget - d[v, t]
        splits = list(np.arange(b1, b1_max + eps, step))
        if splits[-1] < b1_max - eps:
            splits.append(b1_max)
        for b in splits:
            first = _tie_rule_rg(problem, space, prefix, s, v, b, depth - 1, step)
            if first is None:
                continue
            p1 = prefix + first[1]
            second = _tie_rule_rg(problem, space, p1, v, t, budget - problem.world.check_path(p1) + problem.world.check_path(prefix),
                                  depth - 1, step)
            if second is not None and v == space.end:
                second = (0.0, [])
            if second is not None and first[0] + second[0] > best[0]:
                best = (first[0] + second[0], first[1] + second[1])
    return best


@pytest.mark.parametrize("end,budget,depth", [(26, 22.0, 1), (0, 12.5, 1), (26, 22.0, 2), (0, 12.5, 2), (5, 17.5, 2)])
def test_rg_breaks_ties_as_its_rule_says(area_one, end, budget, depth):
    """With an f that ties many walks exactly (distinct vertices visited), RG's walk is the one its
    tie rule picks (the plain recursion above): ties of detours go to the cheapest, and a split
    replaces the best so far only when it gains strictly more."""
    counting = Problem(_counting_model(area_one), 0, end, budget)
    rg = _RecursiveGreedy(counting, RGOptions(depth=depth, split_step=2.5))
    gain, tail = rg.solve(0, end, budget, depth)
    assert (gain, list(tail)) == _tie_rule_rg(counting, WalkSpace(counting), [0], 0, end, budget, depth, 2.5)


# ------------------------------------------------------------------------------ genetic algorithm, its answer and crossover


def test_ga_answers_the_best_walk_it_ever_scored(model):
    """Without elitism (and with random parents, mutants only) a generation can lose the best walk
    so far: the answer is still the best walk of every generation scored, and progress reports
    the best so far, not the last generation's."""
    lost = 0
    for seed in range(3):
        seen = []
        res = run_planner("ga", Problem(model, 0, 26, 30.0), np.random.default_rng(seed),
                          GAOptions(population=10, generations=6, elite=0, tournament=1, offspring_ratio=0.0),
                          lambda done, total, info, seen=seen: seen.append(info["best_mi"]))
        history = res.extra["best_per_generation"]
        assert res.mi == max(history) and seen == list(np.maximum.accumulate(history))
        lost += history[-1] < max(history)
    assert lost >= 2  # the case this is about


def test_ga_answers_the_shortest_of_its_best_walks(area_one):
    """With an f that ties many walks exactly (distinct vertices visited, capped at 10), the answer
    is the shortest (fewest vertices) of the best walks scored, the first scored of those."""
    from types import SimpleNamespace

    problem = Problem(SimpleNamespace(world=area_one, f=lambda walk: float(min(len(set(walk)), 10))), 0, 26, 30.0)
    ga = _GA(problem, np.random.default_rng(0), GAOptions(population=20, generations=5))
    best, f, _ = ga.run(None)
    top = [w for w, g in ga.fitness.items() if g == max(ga.fitness.values())]
    assert f == max(ga.fitness.values()) and best == min(top, key=len)
    assert len({len(w) for w in top}) > 1  # the tie this is about


def _replayed_crossover(p1, p2, seed, cost, budget, p=0.9):
    """GA crossover written out, its draws replayed from ``default_rng(seed)``."""
    r = np.random.default_rng(seed)
    common = sorted(set(p1[1:-1]) & set(p2[1:-1]))
    if r.random() >= p or not common:
        return p1
    c = common[r.integers(len(common))]
    i = int(r.choice([n for n in range(1, len(p1) - 1) if p1[n] == c]))
    j = int(r.choice([n for n in range(1, len(p2) - 1) if p2[n] == c]))
    return next((ch for ch in (p1[:i] + p2[j:], p2[:j] + p1[i:]) if cost(list(ch)) <= budget + 1e-9), p1)


def test_ga_crossover_of_walks_that_revisit_their_start_or_spend_the_budget(model, tmp_path):
    """Crossover, replayed, on walks written out: v_s revisited inside both parents (it is a
    common inner vertex, crossed at an inner position only: a crossing at position 0 would draw
    otherwise), and on a line a parent whose cost adds up to just over its budget of 2.4 m (its
    child that is itself is kept: BUDGET_EPS absorbs the rounding)."""
    from tests.conftest import small_spec, write_world

    w = model.world
    p1 = tuple([0, 1, 0] + w.shortest_path(0, 26)[1:])
    p2 = tuple([0, 2, 0] + w.shortest_path(0, 26)[1:])
    ga = _GA(Problem(model, 0, 26, 30.0), np.random.default_rng(0), GAOptions())
    for seed in range(40):
        ga.rng = np.random.default_rng(seed)
        assert ga.crossover(p1, p2) == _replayed_crossover(p1, p2, seed, w.check_path, 30.0), seed
    folder = write_world(tmp_path / "line", small_spec(name="line", vertices=[[0.3, 1.0], [0.4, 1.0], [0.5, 1.0], [1.5, 1.0]],
                                                       edges=[[0, 1], [1, 2], [2, 3]]))
    line = RewardModel.for_world(load_world(folder), "paper")
    p1, p2 = (0, 1, 2, 3, 2, 1, 0), (0, 1, 0)
    assert line.world.check_path(list(p1)) > 2.4
    ga = _GA(Problem(line, 0, 0, 2.4), np.random.default_rng(0), GAOptions())
    got = set()
    for seed in range(40):
        ga.rng = np.random.default_rng(seed)
        got.add(ga.crossover(p1, p2))
        ga.rng = np.random.default_rng(seed)
        assert ga.crossover(p1, p2) == _replayed_crossover(p1, p2, seed, line.world.check_path, 2.4), seed
    assert got == {p1, p2}


# ------------------------------------------------------------------------------ walk space, on mixed edge lengths


def test_random_walk_stops_at_its_first_arrival_where_it_could_go_on(tmp_path):
    """On a line 0 -0.1- 1 -0.1- 2 -1.0- 3 (v_t = 3), a walk 2 -> 1 within 0.5 m must step onto its
    goal first (the way on past 3 cannot come back in time) and ends there, although the 0.4 m left
    would let it go on to 0 and back."""
    from tests.conftest import small_spec, write_world

    folder = write_world(tmp_path / "line", small_spec(name="line", vertices=[[0.3, 1.0], [0.4, 1.0], [0.5, 1.0], [1.5, 1.0]],
                                                       edges=[[0, 1], [1, 2], [2, 3]]))
    space = WalkSpace(Problem(RewardModel.for_world(load_world(folder), "paper"), 0, 3, 5.0))
    for seed in range(5):
        assert space.random_walk(2, 1, 0.5, np.random.default_rng(seed)) == [2, 1]
        assert space.random_walk(0, 1, 0.5, np.random.default_rng(seed)) == [0, 1]


def test_shift_mutates_a_cut_of_one_edge(model):
    """v_s next to v_t: a shift whose sub-walk is the whole walk cuts it to that one edge, a walk
    of 2 vertices, which the mutation then replaces by a detour (only a cut to one vertex, a whole
    tour, leaves the walk as it was); replayed with the same draws."""
    problem = Problem(model, 0, 1, 15.0)
    space = WalkSpace(problem)
    walk = tuple(space.random_walk(0, 1, 15.0, np.random.default_rng(0)))
    edge = 0
    for k in range(60):
        got = space.shift(walk, 15.0, np.random.default_rng(k))
        check_answer(problem, list(got))
        replay = np.random.default_rng(k)
        i, j = sorted(int(x) for x in replay.choice(len(walk), size=2, replace=False))
        cut = walk[:i] + tuple(space.leg(walk[i], walk[j])) + walk[j + 1:]
        assert got == space.mutate(cut, 15.0, replay)
        edge += cut == (0, 1) and got != walk
    assert edge >= 1

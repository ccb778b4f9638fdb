"""Genetic algorithm over valid walks (Wei, Frincu & Zheng), as compared in the paper.

A chromosome is a valid walk v_s -> v_t within the budget (the walk space of
``planners.walks``); fitness is f_D. The initial population is random feasible walks (constrained
exploration walked to the end of the budget). Each generation:

- elitism: the ``elite`` best walks pass unchanged;
- the other places are filled with offspring and mutants: each place is an offspring with
  probability ``offspring_ratio`` = 0.7 (so 70 % on average, not an exact split), else a mutant;
  each parent is the winner of a tournament of ``tournament`` walks drawn at random;
- crossover (probability ``crossover_p``, else the first parent is copied): at a vertex common
  to both parents (not their ends), p1[:i] + p2[j:] with p1[i] = p2[j]; a child over budget is
  rejected for the other child p2[:j] + p1[i:], and if that is over too, the first parent is kept;
- mutation: a random sub-walk p[i..j] is replaced by a random feasible detour p[i] -> p[j] that
  fits the budget the rest of the walk leaves.

Equal effort with RL as in the paper: population x generations walks (100 x 50 = 5000 for
area_one, 100 x 100 for area_two). Fitness is cached per walk, so clones are not re-scored.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from robot_ipp.env import BUDGET_EPS
from robot_ipp.errors import UserError
from robot_ipp.planners import PlanResult, Problem, Progress
from robot_ipp.planners.walks import WalkSpace


@dataclass(frozen=True)
class GAOptions:
    """Options of the genetic algorithm (defaults: the settings of the paper's comparison)."""

    population: int = 100
    """walks per generation."""
    generations: int = 50
    """generations (the paper: 50 on area_one, 100 on area_two); the first is the random one."""
    tournament: int = 10
    """walks drawn per tournament."""
    crossover_p: float = 0.9
    """probability that an offspring is a crossover (else a copy of its first parent)."""
    offspring_ratio: float = 0.7
    """probability that a non-elite place is filled by an offspring (else by a mutant)."""
    elite: int = 2
    """best walks copied unchanged into the next generation."""


class _GA:
    def __init__(self, problem: Problem, rng: np.random.Generator, opts: GAOptions):
        if opts.population < 2 or opts.generations < 1 or not (1 <= opts.tournament <= opts.population):
            raise UserError(f"ga needs --population >= 2 (got {opts.population}), --generations >= 1 (got "
                            f"{opts.generations}) and a tournament of 1 to --population walks (its tournament is "
                            f"{opts.tournament}, so --population >= {max(2, opts.tournament)})")
        self.problem, self.rng, self.opts = problem, rng, opts
        self.space = WalkSpace(problem)
        self.budget = problem.budget
        self.fitness: dict[tuple[int, ...], float] = {}

    def score(self, walk: tuple[int, ...]) -> float:
        f = self.fitness.get(walk)
        if f is None:
            f = self.fitness[walk] = self.problem.model.f(list(walk))
        return f

    def cost(self, walk) -> float:
        return self.problem.world.check_path(list(walk))

    def random_walk(self) -> tuple[int, ...]:
        return tuple(self.space.problem_walk(self.rng))

    def select(self, pop: list[tuple[int, ...]], fit: np.ndarray) -> tuple[int, ...]:
        idx = self.rng.choice(len(pop), size=self.opts.tournament, replace=False)
        return pop[int(idx[np.argmax(fit[idx])])]

    def crossover(self, p1: tuple[int, ...], p2: tuple[int, ...]) -> tuple[int, ...]:
        if self.rng.random() >= self.opts.crossover_p:
            return p1
        common = sorted(set(p1[1:-1]) & set(p2[1:-1]))
        if not common:
            return p1
        c = common[self.rng.integers(len(common))]
        i = int(self.rng.choice([k for k in range(1, len(p1) - 1) if p1[k] == c]))
        j = int(self.rng.choice([k for k in range(1, len(p2) - 1) if p2[k] == c]))
        for child in (p1[:i] + p2[j:], p2[:j] + p1[i:]):
            if self.cost(child) <= self.budget + BUDGET_EPS:
                return child
        return p1

    def mutate(self, p: tuple[int, ...]) -> tuple[int, ...]:
        if len(p) < 2:
            return self.random_walk()
        return self.space.mutate(p, self.budget, self.rng)

    def run(self, progress: Progress | None) -> tuple[tuple[int, ...], float, list[float]]:
        o = self.opts
        pop = [self.random_walk() for _ in range(o.population)]
        history = []
        for gen in range(o.generations):
            if gen:
                fit = np.array([self.score(w) for w in pop])
                order = np.argsort(-fit, kind="stable")
                nxt = [pop[k] for k in order[: o.elite]]
                while len(nxt) < o.population:
                    if self.rng.random() < o.offspring_ratio:
                        nxt.append(self.crossover(self.select(pop, fit), self.select(pop, fit)))
                    else:
                        nxt.append(self.mutate(self.select(pop, fit)))
                pop = nxt
            fit = np.array([self.score(w) for w in pop])
            history.append(float(fit.max()))
            if progress is not None:
                progress(gen + 1, o.generations, {"best_mi": max(history)})
        best = max(self.fitness, key=lambda w: (self.fitness[w], -len(w)))
        return best, self.fitness[best], history


def plan_ga(problem: Problem, rng: np.random.Generator, opts: GAOptions, progress: Progress | None = None) -> PlanResult:
    t0 = time.perf_counter()
    ga = _GA(problem, rng, opts)
    best, f, history = ga.run(progress)
    path = list(best)
    return PlanResult(path, float(f), ga.cost(best), time.perf_counter() - t0, None,
                      {"generations": opts.generations, "population": opts.population,
                       "walks_scored": len(ga.fitness), "best_per_generation": history}, len(ga.fitness))

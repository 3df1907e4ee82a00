"""Optimizers: Differential Evolution (chapter 4) and Levenberg-Marquardt.

Differential Evolution (Storn & Price 1997) over a population of NP vectors x_i:

- mutation, one of
  - ``rand/1``            v_i = x_r1 + F (x_r2 - x_r3)                         (eq 4.2)
  - ``best/2``            v_i = x_best + F (x_r1 + x_r2 - x_r3 - x_r4)         (eq 4.3)
  - ``best/1``            v_i = x_best + F (x_r2 - x_r3)                       (eq 4.7)
  - ``current-to-best/1`` v_i = x_i + F (x_best - x_i) + F (x_r2 - x_r3)       (eq 4.8)
  with distinct random indices r_k != i;
- binomial crossover (eq 4.5): u_ji = v_ji if rand_j <= CR or j = I_br, else x_ji;
- greedy selection (eq 4.6): x_i <- u_i if f(u_i) < f(x_i).

F below F_crit = sqrt((1 - CR / 2) / NP) (Zaharie 2002, the second eq 4.6) risks premature
convergence; a warning says so. The population is initialised uniformly in the bounds, or
Gaussian around a centre (sec 5.2.1: the model coefficients are N(0, 1)). The whole
population is evaluated by one call of the cost, so a cost can render it as one batch.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from ..errors import ParameterError

STRATEGIES = ("rand/1", "best/2", "best/1", "current-to-best/1")


def f_crit(cr: float, population: int) -> float:
    """Zaharie's critical mutation factor sqrt((1 - CR/2) / NP)."""
    return float(np.sqrt((1.0 - cr / 2.0) / population))


@dataclass
class OptimizeResult:
    """The best vector, its cost, the learning curve (best cost per generation) and counts."""

    x: np.ndarray
    cost: float
    curve: list[float] = field(default_factory=list)
    evaluations: int = 0
    generations: int = 0
    seconds: float = 0.0
    stop: str = ""


@dataclass(frozen=True)
class DESettings:
    """Differential Evolution settings; the defaults are the paper's (NP 50, F 0.8, CR 0.5)."""

    population: int = 50
    f: float = 0.8
    cr: float = 0.5
    strategy: str = "rand/1"
    generations: int = 100
    tolerance: float = 1e-6  # stop when the best cost improved less than this (relative)
    patience: int = 15  # ... over this many generations
    time_budget: float | None = None  # seconds

    def __post_init__(self):
        if self.strategy not in STRATEGIES:
            raise ParameterError(
                f"unknown DE strategy {self.strategy!r}; choose from {', '.join(STRATEGIES)}"
            )
        if self.population < 5:
            raise ParameterError(f"DE needs a population of at least 5, got {self.population}")
        if not 0 < self.f <= 2:
            raise ParameterError(f"DE's F must be in (0, 2], got {self.f}")
        if not 0 <= self.cr <= 1:
            raise ParameterError(f"DE's CR must be in [0, 1], got {self.cr}")
        if self.generations < 1:
            raise ParameterError(f"DE needs at least one generation, got {self.generations}")


def _distinct(rng, n, i, k):
    """k distinct indices in [0, n) other than i."""
    choice = rng.choice(n - 1, size=k, replace=False)
    return choice + (choice >= i)


def differential_evolution(
    cost: Callable[[np.ndarray], np.ndarray],
    lower: np.ndarray,
    upper: np.ndarray,
    settings: DESettings = DESettings(),
    rng: np.random.Generator | None = None,
    centre: np.ndarray | None = None,
    spread: np.ndarray | float | None = None,
    seed_members: np.ndarray | None = None,
    callback: Callable[[int, float, np.ndarray], None] | None = None,
) -> OptimizeResult:
    """Minimise ``cost`` (a function of a population (NP, D) returning (NP,) costs) within the
    box [lower, upper] by Differential Evolution.

    With ``centre`` the population is Gaussian, N(centre, spread^2), clipped to the box;
    otherwise uniform in the box. ``seed_members`` (k, D) replace the first k members (e.g. a
    closed-form start, so DE never ends worse than it). ``callback(generation, best, x)`` is
    called once per generation.
    """
    rng = rng or np.random.default_rng()
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    dim = len(lower)
    s = settings
    if s.f < f_crit(s.cr, s.population):
        warnings.warn(
            f"DE's F = {s.f} is below F_crit = {f_crit(s.cr, s.population):.3f} for CR = {s.cr} "
            f"and NP = {s.population}: the population may collapse early",
            stacklevel=2,
        )
    start = time.perf_counter()
    if centre is not None:
        sd = np.broadcast_to(np.asarray(1.0 if spread is None else spread, float), (dim,))
        pop = np.asarray(centre, float) + rng.standard_normal((s.population, dim)) * sd
    else:
        pop = lower + rng.random((s.population, dim)) * (upper - lower)
    if seed_members is not None:
        seeds = np.atleast_2d(seed_members)[: s.population]
        pop[: len(seeds)] = seeds
    pop = np.clip(pop, lower, upper)
    fitness = np.asarray(cost(pop), float)
    evaluations = s.population
    best = int(np.argmin(fitness))
    curve = [float(fitness[best])]
    stop = "generations"
    generation = 0
    for generation in range(1, s.generations + 1):
        trial = np.empty_like(pop)
        for i in range(s.population):
            if s.strategy == "rand/1":
                r1, r2, r3 = _distinct(rng, s.population, i, 3)
                v = pop[r1] + s.f * (pop[r2] - pop[r3])
            elif s.strategy == "best/2":
                r1, r2, r3, r4 = _distinct(rng, s.population, i, 4)
                v = pop[best] + s.f * (pop[r1] + pop[r2] - pop[r3] - pop[r4])
            elif s.strategy == "best/1":
                r2, r3 = _distinct(rng, s.population, i, 2)
                v = pop[best] + s.f * (pop[r2] - pop[r3])
            else:
                r2, r3 = _distinct(rng, s.population, i, 2)
                v = pop[i] + s.f * (pop[best] - pop[i]) + s.f * (pop[r2] - pop[r3])
            cross = rng.random(dim) <= s.cr
            cross[rng.integers(dim)] = True  # I_br: at least one component from v
            trial[i] = np.where(cross, v, pop[i])
        trial = np.clip(trial, lower, upper)
        trial_fitness = np.asarray(cost(trial), float)
        evaluations += s.population
        better = trial_fitness < fitness
        pop[better] = trial[better]
        fitness[better] = trial_fitness[better]
        best = int(np.argmin(fitness))
        curve.append(float(fitness[best]))
        if callback is not None:
            callback(generation, curve[-1], pop[best].copy())
        if len(curve) > s.patience:
            old = curve[-1 - s.patience]
            if old - curve[-1] <= s.tolerance * max(abs(old), 1e-12):
                stop = "tolerance"
                break
        if s.time_budget is not None and time.perf_counter() - start > s.time_budget:
            stop = "time budget"
            break
    return OptimizeResult(
        x=pop[best].copy(),
        cost=float(fitness[best]),
        curve=curve,
        evaluations=evaluations,
        generations=generation,
        seconds=time.perf_counter() - start,
        stop=stop,
    )


def batched_jacobian(batch_residuals: Callable[[np.ndarray], np.ndarray], step: float = 1e-6):
    """A forward-difference Jacobian from one call of a residual function that takes a whole
    population (P, D) -> (P, R): x and its D perturbations are evaluated together."""

    def jacobian(x):
        h = step * np.maximum(1.0, np.abs(x))
        points = np.vstack([x, x + np.diag(h)])
        r = batch_residuals(points)
        return ((r[1:] - r[0]) / h[:, None]).T

    return jacobian


def levenberg_marquardt(
    residuals: Callable[[np.ndarray], np.ndarray],
    x0: np.ndarray,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    max_evaluations: int = 200,
    jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
) -> OptimizeResult:
    """Minimise 1/2 |r(x)|^2 by Levenberg-Marquardt (scipy's MINPACK ``lm``), or by its
    bounded trust-region cousin (``trf``) when bounds are given. The cost reported is |r|^2.
    ``jacobian`` (e.g. :func:`batched_jacobian`) replaces scipy's one-by-one differences."""
    start = time.perf_counter()
    curve: list[float] = []
    jac = "2-point" if jacobian is None else jacobian

    def tracked(x):
        r = residuals(x)
        curve.append(float(r @ r))
        return r

    x0 = np.asarray(x0, float)
    if lower is None:
        result = least_squares(tracked, x0, jac=jac, method="lm", max_nfev=max_evaluations)
    else:
        x0 = np.clip(x0, lower + 1e-9, upper - 1e-9)
        result = least_squares(
            tracked, x0, jac=jac, bounds=(lower, upper), method="trf", max_nfev=max_evaluations
        )
    best_so_far = list(np.minimum.accumulate(curve)) if curve else []
    return OptimizeResult(
        x=result.x,
        cost=float(2.0 * result.cost),
        curve=best_so_far,
        evaluations=int(result.nfev),
        generations=int(result.nfev),
        seconds=time.perf_counter() - start,
        stop=str(result.message),
    )

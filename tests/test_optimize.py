import numpy as np
import pytest

from faceset.errors import ParameterError
from faceset.fitting.optimize import (
    STRATEGIES,
    DESettings,
    differential_evolution,
    f_crit,
    levenberg_marquardt,
)


def peaks(x, y):
    """MATLAB's peaks function (Fig 4.9): global minimum -6.551 at (0.228, -1.626), a local
    minimum -3.050 at (-1.347, 0.205)."""
    return (
        3 * (1 - x) ** 2 * np.exp(-(x**2) - (y + 1) ** 2)
        - 10 * (x / 5 - x**3 - y**5) * np.exp(-(x**2) - y**2)
        - np.exp(-((x + 1) ** 2) - y**2) / 3
    )


LOWER, UPPER = np.array([-3.0, -3.0]), np.array([3.0, 3.0])


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_de_finds_the_global_minimum_of_peaks(strategy):
    result = differential_evolution(
        lambda pop: peaks(pop[:, 0], pop[:, 1]),
        LOWER,
        UPPER,
        DESettings(population=15, f=0.8, cr=1.0, strategy=strategy, generations=60),
        rng=np.random.default_rng(1),
    )
    assert result.cost == pytest.approx(-6.5511, abs=1e-3)
    assert result.x == pytest.approx([0.228, -1.626], abs=0.01)
    assert np.all(np.diff(result.curve) <= 0)  # greedy selection never gets worse
    assert result.evaluations == 15 * (result.generations + 1)


def test_local_optimizer_from_the_wrong_basin_stays_there():
    # peaks as a sum of squares: sqrt(peaks + 7) is a residual with the same minima
    local = levenberg_marquardt(
        lambda v: np.array([np.sqrt(peaks(v[0], v[1]) + 7.0), 0.0]), np.array([-1.5, 0.5])
    )
    assert local.x == pytest.approx([-1.347, 0.205], abs=0.01)
    assert local.cost - 7.0 == pytest.approx(-3.050, abs=1e-2)


def test_gaussian_initialisation_and_seed_members():
    seen = []

    def cost(pop):
        seen.append(pop.copy())
        return np.sum(pop**2, axis=1)

    result = differential_evolution(
        cost,
        np.full(4, -10.0),
        np.full(4, 10.0),
        DESettings(population=40, generations=5),
        rng=np.random.default_rng(0),
        centre=np.full(4, 2.0),
        spread=0.5,
        seed_members=np.zeros((1, 4)),
    )
    first = seen[0]
    assert np.allclose(first[0], 0)  # the seed member
    assert first[1:].mean() == pytest.approx(2.0, abs=0.2) and first[1:].std() < 0.7
    assert result.cost == 0.0


def test_time_budget_and_tolerance_stop():
    slow = differential_evolution(
        lambda pop: np.sum(pop**2, axis=1),
        np.full(3, -1.0),
        np.full(3, 1.0),
        DESettings(generations=10_000, tolerance=0.0, time_budget=0.2),
        rng=np.random.default_rng(0),
    )
    assert slow.stop == "time budget" and 0 < slow.generations < 10_000
    flat = differential_evolution(
        lambda pop: np.zeros(len(pop)), np.zeros(2), np.ones(2), DESettings(generations=500)
    )
    assert flat.stop == "tolerance" and flat.generations < 50


def test_f_below_f_crit_warns_and_bad_settings_raise():
    assert f_crit(0.5, 50) == pytest.approx(np.sqrt(0.75 / 50))
    with pytest.warns(UserWarning, match="F_crit"):
        differential_evolution(
            lambda pop: np.sum(pop**2, axis=1),
            -np.ones(2),
            np.ones(2),
            DESettings(population=5, f=0.05, generations=2),
        )
    with pytest.raises(ParameterError):
        DESettings(strategy="rand/9")
    with pytest.raises(ParameterError):
        DESettings(cr=1.5)

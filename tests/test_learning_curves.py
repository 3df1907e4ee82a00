"""learning_curve.png (fitting/report.py): one panel a stage, the curve where its costs are."""

from __future__ import annotations

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from faceset.fitting.report import CURVE, CURVE_PANEL, learning_curves, nice_ticks
from faceset.image.io import read_image


def _result(*curves):
    stages = [
        SimpleNamespace(name=f"stage{k}", seconds=1.5, curve=list(c)) for k, c in enumerate(curves)
    ]
    return SimpleNamespace(stages=stages + [SimpleNamespace(name="none", seconds=0, curve=[])])


def _curve_rows(panel: np.ndarray) -> list[float]:
    """The mean row of the curve's pixels in each column that holds some (left to right)."""
    near = np.abs(panel.astype(int) - CURVE).sum(axis=2) < 60
    return [
        float(np.flatnonzero(near[:, x]).mean()) for x in range(panel.shape[1]) if near[:, x].any()
    ]


def test_each_stage_has_its_panel_with_the_curve_where_its_costs_are(tmp_path):
    """A falling and a rising curve (a stage without a curve gets no panel): two panels side
    by side; in the first the curve starts high and ends low, in the second the reverse, and
    it spans most of the plot's height (the axis fits the costs)."""
    learning_curves(_result([1.0, 0.6, 0.3, 0.25, 0.2], [0.1, 0.2, 0.2, 0.4]), tmp_path / "c.png")
    image = read_image(tmp_path / "c.png")
    width, height = CURVE_PANEL
    assert image.shape == (height, 2 * width, 3)
    falling, rising = _curve_rows(image[:, :width]), _curve_rows(image[:, width:])
    assert falling[0] < falling[-1] and rising[0] > rising[-1]
    for rows in (falling, rising):
        assert abs(rows[0] - rows[-1]) > 0.6 * height


def test_a_fit_without_curves_still_gets_a_figure(tmp_path):
    learning_curves(SimpleNamespace(stages=[]), tmp_path / "c.png")
    assert read_image(tmp_path / "c.png").shape == (CURVE_PANEL[1], CURVE_PANEL[0], 3)


@pytest.mark.parametrize(
    ("lo", "hi", "ticks"),
    [
        (0, 51, [0, 20, 40]),
        (0.2249, 0.2366, [0.225, 0.2275, 0.23, 0.2325, 0.235]),
        (-3, 3, [-2, 0, 2]),
    ],
)
def test_the_ticks_are_round_values_inside_the_axis(lo, hi, ticks):
    assert np.allclose(nice_ticks(lo, hi), ticks)


def test_the_figure_imports_no_plotting_library(tmp_path):
    """Drawing learning_curve.png imports no matplotlib (a fresh process: its import and one
    figure cost more than the OpenCV drawing)."""
    code = (
        "import sys\n"
        "from types import SimpleNamespace as S\n"
        "from faceset.fitting.report import learning_curves\n"
        "stage = S(name='rigid', seconds=1.0, curve=[3.0, 2.0, 1.0])\n"
        f"learning_curves(S(stages=[stage]), {str(tmp_path / 'c.png')!r})\n"
        "print('matplotlib' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert (tmp_path / "c.png").is_file()
    assert out.stdout.strip() == "False"

"""Head-pose accuracy of the fast fit on synthetic ground truth: faces of the synthetic model
at random poses (yaw +-45, pitch +-20, roll +-10), lights and shapes, rendered, with the
landmarks a perfect detector would give (0.5 px noise), as the tests draw them
(``tests/synthetic_faces.py``). Needs nothing outside the repository.

Prints the geodesic rotation error (the angle of R_fit^T R_true) and the per-angle absolute
errors over the faces: median, mean and max.

Run: ``python bench/fit_synthetic.py [--faces 20] [--seed 11]``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from common import REPO

from faceset.fitting.pipeline import FitOptions, Fitter
from faceset.geometry.rotation import rotation_matrix
from faceset.image.observation import Observation
from faceset.model import load_model

sys.path.insert(0, str(REPO))
from tests.synthetic_faces import synthetic_photo  # noqa: E402


def geodesic(a, b) -> float:
    """The angle (degrees) of the rotation between two poses."""
    r = rotation_matrix(a.yaw, a.pitch, a.roll).T @ rotation_matrix(b.yaw, b.pitch, b.roll)
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1.0, 1.0))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faces", type=int, default=20)
    parser.add_argument("--seed", type=int, default=11)
    args = parser.parse_args()
    model = load_model("synthetic")
    fitter = Fitter(model, FitOptions(optimizer="lm", shape_modes=30))
    rng = np.random.default_rng(args.seed)
    rotation, angles = [], []
    for _ in range(args.faces):
        photo = synthetic_photo(model, rng)
        got = fitter.fit(Observation.given(photo.image, photo.landmarks)).pose
        truth = photo.scene.pose
        rotation.append(geodesic(got, truth))
        angles.append(
            [abs(got.yaw - truth.yaw), abs(got.pitch - truth.pitch), abs(got.roll - truth.roll)]
        )
    rotation, angles = np.array(rotation), np.array(angles)
    print(
        f"{args.faces} synthetic faces: geodesic rotation error median {np.median(rotation):.2f}, "
        f"mean {rotation.mean():.2f}, max {rotation.max():.2f} degrees"
    )
    for name, column in zip(("yaw", "pitch", "roll"), angles.T, strict=True):
        print(
            f"  {name:<5} error median {np.median(column):.2f}, mean {column.mean():.2f}, "
            f"max {column.max():.2f}"
        )


if __name__ == "__main__":
    main()

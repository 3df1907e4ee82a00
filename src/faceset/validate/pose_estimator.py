"""A downstream check of a pose dataset: one fixed, simple head-pose estimator trained on real
photos (R), on synthetic images made from one frontal photo of each identity (S) and on both
(S+R), each tested on the real photos of identities it was not trained on.

The estimator: the face cropped square about its landmarks' bounding box (``CROP_SCALE``
times its larger side, the landmarks a detector-and-predictor pipeline gives; the rendered
ones for a synthetic image), grey, ``CROP`` pixels, histogram-equalised; its histogram of
oriented gradients (Dalal & Triggs 2005: 16-pixel blocks of 8-pixel cells, 9 orientations);
ridge regression of the yaw on the standardised features (Hoerl & Kennard 1970),

    w = argmin ||X w - y||^2 + RIDGE ||w||^2.

Nothing of it is tuned to the data: the same estimator trains on every training set, so the
mean absolute yaw error of S against R tells how well the synthetic images stand in for real
photos of a pose, which is what a user of a pose dataset cares about.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..dataset.reader import open_dataset
from ..image.io import read_image

CROP = 64  # pixels of the grey crop
CROP_SCALE = 1.2  # the crop's side over the landmarks' bounding box's larger side
RIDGE = 100.0  # the ridge penalty, on standardised features
TRAINING_SETS = ("R", "S", "S+R")
_HOG = cv2.HOGDescriptor((CROP, CROP), (16, 16), (8, 8), (8, 8), 9)


def features(rgb: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
    """The HOG of the face's grey crop about its ``landmarks`` (68, 2), as float32."""
    lo, hi = landmarks.min(axis=0), landmarks.max(axis=0)
    centre, side = (lo + hi) / 2, CROP_SCALE * float(max(hi - lo))
    s = CROP / max(side, 1.0)
    M = np.array([[s, 0, CROP / 2 - s * centre[0]], [0, s, CROP / 2 - s * centre[1]]])
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    crop = cv2.warpAffine(
        grey, M, (CROP, CROP), flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE
    )
    return _HOG.compute(cv2.equalizeHist(crop)).ravel().astype(np.float32)


@dataclass(frozen=True)
class Sample:
    identity: str
    yaw: float
    x: np.ndarray  # features()


@dataclass(frozen=True)
class RidgeEstimator:
    """yaw = ((x - mean) / scale) . w + intercept: ridge regression on standardised features."""

    mean: np.ndarray
    scale: np.ndarray
    w: np.ndarray
    intercept: float

    def predict(self, x: np.ndarray) -> np.ndarray:
        return ((np.asarray(x, np.float64) - self.mean) / self.scale) @ self.w + self.intercept


def train(samples: Sequence[Sample]) -> RidgeEstimator:
    """The fixed estimator fitted to ``samples``: the features standardised (a constant one
    keeps scale 1), the intercept the mean yaw, and the ridge solution of the centred yaw in
    its dual form when there are fewer samples than features,

        w = Z^T (Z Z^T + RIDGE I)^-1 (y - mean y) = (Z^T Z + RIDGE I)^-1 Z^T (y - mean y)."""
    x = np.stack([s.x for s in samples]).astype(np.float64)
    y = np.array([s.yaw for s in samples], np.float64)
    mean, scale = x.mean(axis=0), x.std(axis=0)
    scale[scale == 0] = 1.0
    z, centred = (x - mean) / scale, y - y.mean()
    n, d = z.shape
    if n <= d:
        w = z.T @ np.linalg.solve(z @ z.T + RIDGE * np.eye(n), centred)
    else:
        w = np.linalg.solve(z.T @ z + RIDGE * np.eye(d), z.T @ centred)
    return RidgeEstimator(mean, scale, w, float(y.mean()))


def held_out_errors(
    train_sets: dict[str, list[Sample]], tests: list[Sample]
) -> dict[str, list[tuple[float, float]]]:
    """Per training set, (labelled yaw, predicted - labelled yaw) of every test sample, each
    identity's real photos predicted by the estimator trained on that set's samples of the
    *other* identities (leave one identity out: it never saw the identity)."""
    out = {}
    identities = sorted({t.identity for t in tests})
    for name, samples in train_sets.items():
        errors = []
        for identity in identities:
            others = [s for s in samples if s.identity != identity]
            own = [t for t in tests if t.identity == identity]
            if not others or not own:
                continue
            predicted = train(others).predict(np.stack([t.x for t in own]))
            errors += [(t.yaw, float(p) - t.yaw) for p, t in zip(predicted, own, strict=True)]
        out[name] = errors
    return out


def held_out_mae(train_sets: dict[str, list[Sample]], tests: list[Sample]) -> dict:
    """Per training set, the mean absolute yaw error on ``tests`` (:func:`held_out_errors`)."""
    return {name: _mae(e) for name, e in held_out_errors(train_sets, tests).items()}


def _mae(errors: list[tuple[float, float]]) -> float:
    return float(np.mean([abs(e) for _, e in errors])) if errors else float("nan")


def bias_by_yaw(errors: list[tuple[float, float]]) -> dict[str, float]:
    """The mean signed error per labelled yaw ({yaw: mean(predicted - labelled)}): an
    estimator that reads the test photos as less turned than their labels (a training set
    whose turned faces differ from the photos') shows negative values at positive yaws and
    positive ones at negative yaws."""
    by_yaw: dict[float, list[float]] = {}
    for yaw, e in errors:
        by_yaw.setdefault(yaw, []).append(e)
    return {f"{y:g}": float(np.mean(v)) for y, v in sorted(by_yaw.items())}


def real_on_synthetic(real: Sequence[Sample], synthetic: Sequence[Sample]) -> dict[str, float]:
    """The other direction of the check, a diagnostic: the estimator trained on the real
    photos of the other identities reads each identity's synthetic images; their mean signed
    error per labelled yaw of the real photos (each synthetic label rounded to the nearest,
    so that a jitter cluster joins its base view).

    Beside the S row of :func:`bias_by_yaw` it tells two causes apart: synthetic faces that
    turn more than real ones at the same label are read as *more* turned here where the S
    estimator reads the photos as less turned (opposite signs), while images that differ
    from the photos in appearance alone are read as less turned both ways (the regression
    falls back toward the mean yaw on features unlike its training set's)."""
    yaws = np.array(sorted({s.yaw for s in real}), np.float64)
    errors = held_out_errors({"R": list(real)}, list(synthetic))["R"]
    rounded = [(float(yaws[np.argmin(np.abs(yaws - y))]), e) for y, e in errors]
    return bias_by_yaw(rounded)


def real_samples(splits: dict, real: dict) -> list[Sample]:
    """Every real photo of the experiment (input and test images) with its labelled yaw,
    cropped about the landmarks found for it."""
    out = []
    for frontal, tests in splits.values():
        for im in [frontal, *tests]:
            out.append(
                Sample(im.identity, im.yaw, features(read_image(im.path), real[im.path].landmarks))
            )
    return out


def synthetic_samples(folder: Path, identities) -> list[Sample]:
    """The images of the dataset in ``folder`` of ``identities``, labelled with the yaw they
    were rendered at, cropped about their rendered landmarks."""
    dataset = open_dataset(folder)
    return [
        Sample(
            r["identity"],
            float(r["yaw"]),
            features(
                read_image(dataset.image_path(r["file_name"])), np.reshape(r["landmarks"], (68, 2))
            ),
        )
        for r in dataset.rows(["identity", "yaw", "file_name", "landmarks"])
        if r["identity"] in identities
    ]


def downstream_pose(splits: dict, real: dict, synthetic: Path, quiet: bool = True) -> dict:
    """The estimator's held-out yaw MAE (degrees) trained on R, S and S+R
    (:func:`held_out_errors`), the test photos every identity's real photos, the ratio
    MAE(S) / MAE(R) (the target: at most 1.1), each set's :func:`bias_by_yaw` and, as "R on
    S", :func:`real_on_synthetic`."""
    r = real_samples(splits, real)
    s = synthetic_samples(synthetic, set(splits))
    errors = held_out_errors({"R": r, "S": s, "S+R": s + r}, r)
    mae = {name: _mae(e) for name, e in errors.items()}
    return {
        "mae": mae,
        "ratio_s_over_r": mae["S"] / mae["R"] if mae["R"] > 0 else float("nan"),
        "bias_by_yaw": {
            **{name: bias_by_yaw(e) for name, e in errors.items()},
            "R on S": real_on_synthetic(r, s),
        },
        "samples": {"R": len(r), "S": len(s)},
    }

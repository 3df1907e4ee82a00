"""Does a fit look like a face? Checks that flag a fit whose landmarks are not on a face.

A landmark predictor always answers with a face-shaped set of points, wherever its box is
(dlib's regression trees start from the mean shape), and the model fits any face-shaped set
of points well: on an upside-down photo, landmarks predicted upright over the inverted face fit
with an NME as low as on the upright photo. The fit's own residual and the shape's likelihood
therefore catch only gross failures; the photo itself has to be asked. Three checks:

- **Orientation at the landmarks**: the photo is cut out around the landmarks, aligned by
  them (eyes level, :func:`~faceset.image.landmarks.eye_alignment`), and dlib's HOG detector
  scores that crop as it is and turned by 90, 180 and 270 degrees. A face that the detector
  finds turned (score above ``TURNED_SCORE``) but not as aligned (``margin`` below it) means
  the landmarks do not follow the face: the photo is upside down or sideways.
  Where the aligned crop shows little of a face, the whole photo (its working copy) is
  searched turned by 90, 180 and 270 degrees: a clear face there is reported the same way.
- **Landmark residual**: the fit's NME above ``MAX_NME`` (the model cannot follow them).
- **Shape likelihood**: the identity coefficients are ~N(0, 1) under the model (sigma is
  folded into the basis), so their mean square is a chi-square over K, 1 on average; above
  ``MAX_SHAPE_CHI2`` the shape is one the model gives next to no probability.

:func:`plausibility` returns the reasons (empty: plausible). ``faceset fit`` prints them as a
warning and ``faceset make`` refuses such a fit unless told ``--allow-implausible``.
"""

from __future__ import annotations

import contextlib
import contextvars
import warnings
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import FacesetError, FacesetWarning

CROP_SIDE = 200  # the aligned crop: eyes at 35% and 65% across, 40% down
TURNED_SCORE = 0.3  # HOG score of a clearly found face
MARGIN = 0.3  # the turned crop must beat the aligned one by this much
MAX_NME = 0.12
MAX_SHAPE_CHI2 = 4.0
# set by ``faceset make --allow-implausible`` around a run (see :func:`allowed`)
_ALLOWED = contextvars.ContextVar("allow_implausible_fits", default=False)


class ImplausibleFitWarning(FacesetWarning):
    """A fit whose landmarks do not look like the face in the photo."""

    label = "warning"


class ImplausibleFitError(FacesetError):
    """``faceset make`` refuses to build a dataset from an implausible fit."""


@dataclass(frozen=True)
class Plausibility:
    reasons: tuple[str, ...]
    scores: dict  # HOG score of the aligned crop per rotation (degrees)

    @property
    def plausible(self) -> bool:
        return not self.reasons

    def message(self, name: str = "the fit") -> str:
        return f"{name} does not look like a face: " + "; ".join(self.reasons)


def aligned_crop(rgb: np.ndarray, landmarks: np.ndarray, side: int = CROP_SIDE) -> np.ndarray:
    """The photo around ``landmarks``, eyes level at 35% / 65% across and 40% down."""
    from ..image.landmarks import eye_alignment

    matrix = eye_alignment(landmarks, (0.35 * side, 0.4 * side), (0.65 * side, 0.4 * side))
    return cv2.warpAffine(
        np.ascontiguousarray(rgb),
        matrix,
        (side, side),
        flags=cv2.INTER_AREA,
        borderMode=cv2.BORDER_REPLICATE,
    )


def orientation_scores(crop: np.ndarray) -> dict[int, float]:
    """dlib HOG's best score on ``crop`` turned by 0, 90, 180 and 270 degrees (counter-
    clockwise); -1 where it finds nothing above its -1 threshold."""
    from ..image.detect import _hog

    scores = {}
    for quarter in range(4):
        turned = np.ascontiguousarray(np.rot90(crop, quarter))
        _, found, _ = _hog().run(turned, 1, -1.0)
        scores[90 * quarter] = float(max(found, default=-1.0))
    return scores


def turned_photo_face(rgb: np.ndarray) -> tuple[int, float] | None:
    """(degrees, score) of the best face dlib's HOG finds in the photo's working copy turned
    by 90, 180 or 270 degrees, when it scores above ``TURNED_SCORE + MARGIN``; else None."""
    from ..image.detect import _hog
    from ..image.working import working_copy

    small, _ = working_copy(rgb)
    best = None
    for quarter in (1, 2, 3):
        _, found, _ = _hog().run(np.ascontiguousarray(np.rot90(small, quarter)), 1, 0.0)
        score = float(max(found, default=-1.0))
        if score > TURNED_SCORE + MARGIN and (best is None or score > best[1]):
            best = (90 * quarter, score)
    return best


def plausibility(rgb: np.ndarray, landmarks: np.ndarray, nme: float, shape=None) -> Plausibility:
    """The reasons a fit (its photo, 68 landmarks, NME and identity coefficients) does not
    look like a face; see the module docstring."""
    reasons = []
    scores = orientation_scores(aligned_crop(rgb, landmarks))
    best_turn = max((90, 180, 270), key=lambda d: scores[d])
    if scores[best_turn] > TURNED_SCORE and scores[best_turn] > scores[0] + MARGIN:
        reasons.append(
            f"the face in the photo is turned by {best_turn} degrees against the landmarks "
            f"(detector score {scores[best_turn]:.2f} turned, {scores[0]:.2f} as fitted): "
            "is the photo upside down or sideways?"
        )
    elif scores[0] < TURNED_SCORE:  # little evidence at the landmarks: a turned face elsewhere?
        turned = turned_photo_face(rgb)
        if turned is not None:
            reasons.append(
                f"the photo holds a face turned by {turned[0]} degrees (detector score "
                f"{turned[1]:.2f}) while the fitted landmarks score {scores[0]:.2f}: is the "
                "photo upside down or sideways?"
            )
    if np.isfinite(nme) and nme > MAX_NME:
        reasons.append(f"the model fits the landmarks poorly (NME {nme:.3f} > {MAX_NME})")
    if shape is not None and len(shape):
        chi2 = float(np.mean(np.square(shape)))
        if chi2 > MAX_SHAPE_CHI2:
            reasons.append(
                f"the fitted shape is unlikely under the model (mean square coefficient "
                f"{chi2:.1f} > {MAX_SHAPE_CHI2})"
            )
    return Plausibility(tuple(reasons), scores)


def check_fit(rgb: np.ndarray, result) -> Plausibility:
    """:func:`plausibility` of a :class:`~faceset.fitting.pipeline.FitResult`."""
    return plausibility(rgb, result.landmarks, result.nme, result.scene.coefficients.shape)


@contextlib.contextmanager
def allowed(allow: bool = True):
    """Within this block :func:`enforce` warns about an implausible fit instead of refusing
    it (``faceset make --allow-implausible``)."""
    token = _ALLOWED.set(allow)
    try:
        yield
    finally:
        _ALLOWED.reset(token)


def is_allowed() -> bool:
    """Whether this code runs within :func:`allowed` (an implausible fit only warns)."""
    return _ALLOWED.get()


def warn(rgb: np.ndarray, result, name: str) -> Plausibility:
    """Check a fit and emit an :class:`ImplausibleFitWarning` when it is implausible."""
    check = check_fit(rgb, result)
    if not check.plausible:
        warnings.warn(check.message(name), ImplausibleFitWarning, stacklevel=2)
    return check


def enforce(rgb: np.ndarray, result, name: str) -> Plausibility:
    """For a dataset: refuse an implausible fit with :class:`ImplausibleFitError`, unless
    within :func:`allowed`, where it is a warning."""
    check = check_fit(rgb, result)
    if check.plausible:
        return check
    if not _ALLOWED.get():
        raise ImplausibleFitError(
            check.message(name) + "; no dataset made from it (check the fit's overlay.png, "
            "give corrected landmarks, or pass --allow-implausible)"
        )
    warnings.warn(
        check.message(name) + " (made anyway: --allow-implausible)",
        ImplausibleFitWarning,
        stacklevel=2,
    )
    return check

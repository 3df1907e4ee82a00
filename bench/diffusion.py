"""The own Perona-Malik kernel (image/preprocess.py) against OpenCV's
``ximgproc.anisotropicDiffusion``: the largest difference of their outputs and the time of each,
at the steps 0.1 and 0.2 (faceset's) with faceset's iterations and edge threshold, on a photo's
face crop at the working size (as the fit diffuses it) and on a 0/200 step edge (overshoot:
values outside [0, 200]); and OpenCV at 0.1 with twice the iterations (the same diffusion time
as faceset's 0.2); and OpenCV's K (whose unit is not a grey level) that comes closest to
faceset's output, over a grid. Single-threaded.

    python bench/diffusion.py [PHOTO]

PHOTO: default the first development photo (../shared/data/photos-dev), else the astronaut of
scikit-image."""

from __future__ import annotations

import sys
import time

import cv2
import numpy as np

from faceset.fitting.appearance import WORK_SIZE
from faceset.image.detect import find_face
from faceset.image.io import read_image
from faceset.image.preprocess import DEFAULT_ITERATIONS, anisotropic_diffusion

K = 15.0  # faceset's edge threshold (anisotropic_diffusion's default)
REPEATS = 5


def _photo() -> tuple[str, np.ndarray]:
    if len(sys.argv) > 1:
        return sys.argv[1], read_image(sys.argv[1])
    from common import REPO

    first = REPO.parent / "shared" / "data" / "photos-dev" / "person01" / "img1.jpg"
    if first.is_file():
        return str(first), read_image(first)
    import skimage.data

    return "skimage.data.astronaut()", skimage.data.astronaut()


def _crop(rgb: np.ndarray) -> np.ndarray:
    """The face box's square crop (twice its side) at the working size."""
    box = find_face(rgb).box
    side = 2 * max(box.width, box.height)
    x0 = int(max(0, box.x + box.width / 2 - side / 2))
    y0 = int(max(0, box.y + box.height / 2 - side / 2))
    crop = rgb[y0 : y0 + int(side), x0 : x0 + int(side)]
    return cv2.resize(crop, (WORK_SIZE, WORK_SIZE), interpolation=cv2.INTER_AREA)


def _timed(fn, *args) -> tuple[np.ndarray, float]:
    out = fn(*args)  # compiles (numba) and warms the caches
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        out = fn(*args)
        times.append(time.perf_counter() - start)
    return out, float(np.median(times))


def compare(name: str, image: np.ndarray) -> None:
    for step, cv_step, cv_iterations in (
        (0.1, 0.1, DEFAULT_ITERATIONS),
        (0.2, 0.2, DEFAULT_ITERATIONS),
        (0.2, 0.1, 2 * DEFAULT_ITERATIONS),
    ):
        ours, t_ours = _timed(anisotropic_diffusion, image, DEFAULT_ITERATIONS, step, K)
        theirs, t_cv = _timed(cv2.ximgproc.anisotropicDiffusion, image, cv_step, K, cv_iterations)
        diff = np.abs(ours.astype(int) - theirs.astype(int))
        print(
            f"{name}: faceset step {step} x {DEFAULT_ITERATIONS} ({t_ours * 1e3:.1f} ms) vs "
            f"OpenCV step {cv_step} x {cv_iterations} ({t_cv * 1e3:.1f} ms, "
            f"{t_ours / t_cv:.2f}x faster): max |difference| {diff.max()}, mean "
            f"{diff.mean():.2f} grey levels; range faceset {ours.min()}..{ours.max()}, "
            f"OpenCV {theirs.min()}..{theirs.max()}"
        )


def closest_k(name: str, image: np.ndarray) -> None:
    """OpenCV's edge threshold nearest faceset's output at each step (least mean difference)."""
    for step in (0.1, 0.2):
        ours = anisotropic_diffusion(image, DEFAULT_ITERATIONS, step, K).astype(int)
        rows = []
        for k in (*np.arange(0.01, 0.1, 0.01), 0.2, 0.5, 1.0, 5.0, K, 50.0):
            theirs = cv2.ximgproc.anisotropicDiffusion(image, step, float(k), DEFAULT_ITERATIONS)
            diff = np.abs(ours - theirs.astype(int))
            rows.append((diff.mean(), diff.max(), float(k)))
        mean, top, k = min(rows)
        print(
            f"{name}: step {step}: OpenCV's closest K is {k:g} (mean |difference| {mean:.2f}, "
            f"max {top} grey levels)"
        )


def main() -> None:
    cv2.setNumThreads(1)
    where, rgb = _photo()
    print(f"photo: {where}; crop {WORK_SIZE} px; K = {K}")
    crop = _crop(rgb)
    compare("photo crop", crop)
    closest_k("photo crop", crop)
    edge = np.zeros((WORK_SIZE, WORK_SIZE, 3), np.uint8)
    edge[:, WORK_SIZE // 2 :] = 200
    compare("0/200 step", edge)


if __name__ == "__main__":
    main()

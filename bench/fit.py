"""Fitting speed per stage on Pointing'04 photos (384x288), one core.

Prints, averaged over the images: detection, landmarks, the rigid stage (closed-form pose, LM,
sliding jaw, linear shape), colour, light and shape stages, for the fast path (``lm``) and the
full DE path (``de+lm``), and the DE cost evaluations per second of each DE stage.
Targets: fast path <= 0.15 s per photo including detection (eos with dlib takes
about 0.13 s); full DE path <= 5 s per photo.

Run: ``NUMBA_NUM_THREADS=1 python bench/fit.py [--images 10]``.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np
from common import pointing04_rows

from faceset import reconstruct as rc
from faceset.fitting.pipeline import FitOptions
from faceset.image.detect import find_face
from faceset.image.io import read_image
from faceset.image.landmarks import predict_landmarks
from faceset.model import load_model


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--images", type=int, default=10)
    args = parser.parse_args()
    rows = pointing04_rows((1,))[: args.images]
    model = load_model("ict")
    photos = [read_image(r["file"]) for r in rows]
    fitters = {name: rc.fitter(model, FitOptions(optimizer=name)) for name in ("lm", "de+lm")}
    for fitter in fitters.values():  # warm-up: numba loads its cache, dlib its models
        fitter.fit(rc.observe(photos[0]))
    detect, marks = [], []
    for rgb in photos:
        t0 = time.perf_counter()
        box = find_face(rgb).box
        t1 = time.perf_counter()
        predict_landmarks(rgb, box)
        t2 = time.perf_counter()
        detect.append(t1 - t0)
        marks.append(t2 - t1)
    print(
        f"{len(photos)} photos; detection {1000 * np.mean(detect):.1f} ms, "
        f"landmarks {1000 * np.mean(marks):.1f} ms"
    )
    for name, fitter in fitters.items():
        per_stage, evaluations, totals = defaultdict(list), defaultdict(list), []
        for rgb in photos:
            result = fitter.fit(rc.observe(rgb))
            totals.append(result.seconds)
            for stage in result.stages[1:]:
                per_stage[stage.name].append(stage.seconds)
                evaluations[stage.name].append(stage.evaluations)
        stages = "  ".join(f"{k} {1000 * np.mean(v):.0f} ms" for k, v in per_stage.items())
        total = 1000 * np.mean(totals)
        print(f"{name:>6}: total {total:.0f} ms per photo (incl. detection) | {stages}")
        if name != "lm":
            rates = "  ".join(
                f"{k} {np.sum(evaluations[k]) / np.sum(per_stage[k]):.0f}/s"
                for k in per_stage
                if k != "rigid"
            )
            print(f"        DE cost evaluations per second: {rates}")


if __name__ == "__main__":
    main()

"""Each landmarker across ordinary photos: does it find the face, and how well does the fit
match its points.

For every photo of ``../shared/data/photos-dev/`` (``labels.csv``: press and portrait photos
of 13 people, no pose labels): the face box of faceset's detector (the default ``find_face``),
then each landmarker on that box, then faceset's fast fit (``--optimizer lm``) of its points.
Prints per landmarker: photos with landmarks (a face mesh that finds no face in the box
counts as a miss: the fit would fall back to dlib), fits flagged poor (landmark NME above
``fitting.pipeline.POOR_FIT_NME``), the fit's landmark NME (reprojected vs detected points over
the inter-ocular distance: mean, median, max) and the landmarker's time per photo; then how
far each landmarker's fitted yaw is from the others' (mean absolute difference), the only
pose evidence these photos give.

Run: ``python bench/landmarkers.py [--landmarker dlib mediapipe facemesh]``.
"""

from __future__ import annotations

import argparse
import csv
import time
from itertools import combinations

import numpy as np
from common import shared_dir

from faceset import reconstruct as rc
from faceset.errors import FacesetError
from faceset.fitting.pipeline import POOR_FIT_NME, FitOptions
from faceset.image.detect import find_face
from faceset.image.io import read_image
from faceset.image.registry import landmarker, landmarker_names
from faceset.model import load_model


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument(
        "--landmarker", nargs="+", default=list(landmarker_names()), choices=landmarker_names()
    )
    args = parser.parse_args()
    root = shared_dir() / "data" / "photos-dev"
    rows = list(csv.DictReader((root / "labels.csv").read_text().splitlines()))
    fitter = rc.fitter(load_model("ict"), FitOptions(optimizer="lm"))
    found = {k: 0 for k in args.landmarker}
    poor = {k: 0 for k in args.landmarker}
    nmes = {k: [] for k in args.landmarker}
    seconds = {k: [] for k in args.landmarker}
    yaws = {k: {} for k in args.landmarker}
    no_face = []
    for row in rows:
        rgb = read_image(root / row["path"])
        try:
            box = find_face(rgb).box
        except FacesetError:
            no_face.append(row["path"])
            continue
        for name in args.landmarker:
            t0 = time.perf_counter()
            marks = landmarker(name).landmarks(rgb, box)
            seconds[name].append(time.perf_counter() - t0)
            if marks is None:
                print(f"{row['path']}: {name} found no face in the box")
                continue
            found[name] += 1
            result = fitter.fit(rc.Observation.given(rgb, marks, name))
            nmes[name].append(result.nme)
            poor[name] += result.nme > POOR_FIT_NME
            yaws[name][row["path"]] = result.pose.yaw
    print(f"{len(rows)} photos, {len(rows) - len(no_face)} with a face box ({no_face or 'all'})")
    for name in args.landmarker:
        v = np.array(nmes[name])
        print(
            f"{name:<10} landmarks on {found[name]:3d} / {len(rows) - len(no_face)} | poor fits "
            f"{poor[name]} | fit NME mean {v.mean():.4f} median {np.median(v):.4f} max "
            f"{v.max():.4f} | {1000 * np.mean(seconds[name]):6.1f} ms/photo"
        )
    for a, b in combinations(args.landmarker, 2):
        both = sorted(set(yaws[a]) & set(yaws[b]))
        d = np.array([yaws[a][p] - yaws[b][p] for p in both])
        print(
            f"yaw {a} - {b}: mean abs {np.abs(d).mean():5.2f}, max {np.abs(d).max():5.2f} "
            f"over {len(both)} photos"
        )


if __name__ == "__main__":
    main()

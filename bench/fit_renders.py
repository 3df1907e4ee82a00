"""Head-pose accuracy of the fit on renders at known poses, with dlib in the loop.

Pointing'04's labels are nominal (the subjects turned toward wall marks), so its errors mix the
fit's with the subjects'. Here the truth is exact: each frontal photo (Pointing'04 series 2,
pan 0, by default) is fitted and its textured head rendered by ``faceset make`` at yaws
-50..50 (step 5, pitch 0); dlib marks every render and the fits (faceset's fast path, eos)
start from those landmarks, as in ``fit_quality.py``. The photos' own fits set the renders'
texture, so a frontal fit's error is baked into its renders (it is the same for both
methods). faceset fits its own model's shapes here, eos the Surrey model's: an advantage to
faceset that the labelled photos do not give.

Prints the yaw and pitch errors per method and the correlation of the two methods' yaw errors
over the renders (on the labelled photos ``fit_quality.py`` prints the same).

``--landmarker dlib mediapipe`` adds faceset's fast path on MediaPipe's face mesh landmarks.
The renders' yaw 0 is the frontal photo's dlib-landmark fit, and its texture is placed by that
fit: a bias toward dlib's markup that the photos do not have.

    python bench/fit_renders.py [--photos PHOTO...] [--work DIR] [--landmarker dlib mediapipe]
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path

import numpy as np
from common import add_landmarker_argument, fast_path_name, pointing04_rows
from fit_quality import eos_fitter, summarise

from faceset import reconstruct as rc
from faceset.dataset.make import make_dataset
from faceset.dataset.spec import DatasetSpec
from faceset.fitting.pipeline import FitOptions
from faceset.image.detect import find_face
from faceset.image.io import read_image
from faceset.image.landmarks import predict_landmarks
from faceset.image.registry import landmarker
from faceset.model import load_model


def render_views(photo: Path, out: Path, model) -> None:
    """The fitted head of ``photo`` at yaws -50..50 (step 5), frontal light, grey background."""
    spec = DatasetSpec.parse(
        {
            "size": 256,
            "poses": {"yaw": {"min": -50, "max": 50, "step": 5}, "pitch": 0},
            "lights": {"azimuth": 0, "elevation": 0},
            "background": {"type": "colour", "colour": [0.8, 0.8, 0.8]},
            "fit": {"optimizer": "lm"},
        }
    )
    make_dataset(photo, out, spec, model, quiet=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--photos",
        type=Path,
        nargs="+",
        default=None,
        help="frontal photos (default: Pointing'04 series 2, pan 0)",
    )
    parser.add_argument("--work", type=Path, default=None, help="keep (and reuse) the renders")
    add_landmarker_argument(parser, "eos")
    args = parser.parse_args()
    photos = args.photos or [Path(r["file"]) for r in pointing04_rows((2,), max_pan=0.0)]
    work = args.work or Path(tempfile.mkdtemp())
    model = load_model("ict")
    fitter = rc.fitter(model, FitOptions(optimizer="lm"))
    eos = eos_fitter()
    names = {k: fast_path_name(k) for k in args.landmarker}
    errors = {**{n: [] for n in names.values()}, "eos": []}
    seconds = {k: [] for k in errors}
    yaws = []
    for photo in photos:
        out = work / photo.stem
        if not (out / "images/metadata.csv").is_file():
            render_views(photo, out, model)
        for row in csv.DictReader((out / "images/metadata.csv").read_text().splitlines()):
            rgb = read_image(out / "images" / row["file_name"])
            h, w = rgb.shape[:2]
            box = find_face(rgb).box
            landmarks = predict_landmarks(rgb, box)
            truth = np.array([float(row["yaw"]), float(row["pitch"])])
            yaws.append(truth[0])
            for source, name in names.items():
                marks = landmarks if source == "dlib" else landmarker(source).landmarks(rgb, box)
                if marks is None:
                    print(f"{row['file_name']}: no {source} landmarks, dlib's instead")
                    marks, source = landmarks, "dlib"
                t0 = time.perf_counter()
                pose = fitter.fit(rc.Observation.given(rgb, marks, source)).pose
                seconds[name].append(time.perf_counter() - t0)
                errors[name].append(np.array([pose.yaw, pose.pitch]) - truth)
            if eos is not None:
                t0 = time.perf_counter()
                yaw, pitch = eos(landmarks, w, h)
                seconds["eos"].append(time.perf_counter() - t0)
                errors["eos"].append(np.array([yaw, pitch]) - truth)
    print(f"{len(yaws)} renders of {len(photos)} fitted photos (yaw -50..50, pitch 0); in {work}")
    for name in errors:
        if errors[name]:
            summarise(name, errors[name], yaws, seconds[name])
    if errors["eos"] and errors.get("faceset lm"):
        a, b = (np.array(errors[k])[:, 0] for k in ("faceset lm", "eos"))
        print(f"correlation of the two methods' yaw errors: {np.corrcoef(a, b)[0, 1]:.2f}")


if __name__ == "__main__":
    main()

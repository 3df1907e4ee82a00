"""Head-pose accuracy of the fit on Pointing'04, side by side with eos and a plain PnP.

For every dev image with tilt 0 and |pan| <= 45 (series 1 by default, as the reference
measurement in ../shared/anchors/eos-sfm/README.md), all methods get the same dlib landmarks:

- faceset, fast path (``--optimizer lm``) and full (``de+lm``), ICT model;
- eos ``fit_shape_and_pose`` with its Surrey model (``pip install -r bench/requirements.txt``;
  its yaw sign is flipped to faceset's convention);
- OpenCV ``solvePnP`` of the 68 points to the ICT mean face (focal = image diagonal).

Prints yaw and pitch errors against the (nominal) labels, per pan and overall, the landmark
NME of the faceset fits and the time per fit; then two measures of how much of the error is
the labels' and the landmarks' rather than the fit's: the correlation of faceset's and eos's
yaw errors over the photos, and the yaw MAE left after each subject's mean error (per series)
is removed (a subject who turned further or less than the marks at every pan, or a face whose
landmarks read as turned, is a constant offset).

``--landmarker dlib mediapipe facemesh`` adds faceset's fast path on each face mesh's landmarks
(``image/mesh.py``, ``image/facemesh.py``; eos and solvePnP keep dlib's, whose jaw is the
silhouette they expect).

Run: ``python bench/fit_quality.py [--series 1 2] [--landmarker dlib mediapipe facemesh]
[--no-full]``.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np
from common import add_landmarker_argument, fast_path_name, pointing04_rows, shared_dir

from faceset import reconstruct as rc
from faceset.fitting.pipeline import FitOptions
from faceset.geometry.projection import default_focal
from faceset.geometry.rotation import angles_from_matrix
from faceset.image.detect import find_face
from faceset.image.io import read_image
from faceset.image.landmarks import predict_landmarks
from faceset.image.registry import landmarker
from faceset.model import load_model


def eos_fitter():
    try:
        import eos
    except ImportError:
        print("eos is not installed: pip install -r bench/requirements.txt (skipping eos)")
        return None
    share = shared_dir() / "anchors" / "eos-sfm"
    shape = eos.morphablemodel.load_model(str(share / "sfm_shape_3448.bin"))
    blendshapes = eos.morphablemodel.load_blendshapes(
        str(share / "expression_blendshapes_3448.bin")
    )
    model = eos.morphablemodel.MorphableModel(
        shape.get_shape_model(),
        blendshapes,
        color_model=eos.morphablemodel.PcaModel(),
        vertex_definitions=None,
        texture_coordinates=shape.get_texture_coordinates(),
    )
    mapper = eos.core.LandmarkMapper(str(share / "ibug_to_sfm.txt"))
    edges = eos.morphablemodel.load_edge_topology(str(share / "sfm_3448_edge_topology.json"))
    contour = eos.fitting.ContourLandmarks.load(str(share / "ibug_to_sfm.txt"))
    model_contour = eos.fitting.ModelContour.load(str(share / "sfm_model_contours.json"))

    def fit(landmarks, width, height):
        points = [
            eos.core.Landmark(str(i + 1), [float(x), float(y)])
            for i, (x, y) in enumerate(landmarks)
        ]
        _, pose, _, _ = eos.fitting.fit_shape_and_pose(
            model, points, mapper, width, height, edges, contour, model_contour
        )
        yaw, pitch, roll = pose.get_yaw_pitch_roll()
        return -yaw, pitch  # eos: yaw > 0 when the subject looks to their own left

    return fit


def pnp_fitter(model):
    object_points = model.mean[model.landmarks].astype(np.float64) * np.array([1, -1, -1])

    def fit(landmarks, width, height):
        f = default_focal(width, height)
        K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1]])
        ok, rvec, _ = cv2.solvePnP(
            object_points, landmarks.astype(np.float64), K, None, flags=cv2.SOLVEPNP_ITERATIVE
        )
        R_cv, _ = cv2.Rodrigues(rvec)
        flip = np.diag([1.0, -1.0, -1.0])  # OpenCV camera (y down, z forward) -> faceset's
        yaw, pitch, _ = angles_from_matrix(flip @ R_cv @ flip)
        return yaw, pitch

    return fit


def summarise(name, errors, pans, seconds):
    e = np.array(errors)
    yaw, pitch = np.abs(e[:, 0]), np.abs(e[:, 1])
    by_pan = {p: yaw[np.array(pans) == p].mean() for p in sorted(set(pans))}
    bins = "  ".join(f"{p:+.0f}:{v:4.1f}" for p, v in by_pan.items())
    ms = 1000 * np.mean(seconds)
    print(
        f"{name:<18} yaw MAE {yaw.mean():5.2f} median {np.median(yaw):5.2f} | pitch MAE "
        f"{pitch.mean():5.2f} | {ms:6.1f} ms/fit | yaw MAE by pan {bins}"
    )


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--series", type=int, nargs="+", default=[1])
    parser.add_argument("--max-pan", type=float, default=45.0)
    parser.add_argument("--generations", type=int, default=40, help="DE generations per stage")
    add_landmarker_argument(parser, "eos and solvePnP")
    parser.add_argument("--no-full", action="store_true", help="skip faceset de+lm (slow)")
    args = parser.parse_args()
    rows = pointing04_rows(tuple(args.series), args.max_pan)
    model = load_model("ict")
    fast = rc.fitter(model, FitOptions(optimizer="lm"))
    methods = {fast_path_name(k): (fast, k) for k in args.landmarker}
    if not args.no_full:
        full = rc.fitter(model, FitOptions(optimizer="de+lm", generations=args.generations))
        methods["faceset de+lm"] = (full, "dlib")
    others = {"eos": eos_fitter(), "solvePnP mean face": pnp_fitter(model)}
    errors = {k: [] for k in [*methods, *others]}
    seconds = {k: [] for k in errors}
    nmes = {k: [] for k in methods}
    pans, groups = [], []
    print(f"{len(rows)} Pointing'04 images (series {args.series}, tilt 0, |pan| <= {args.max_pan})")
    for row in rows:
        rgb = read_image(row["file"])
        h, w = rgb.shape[:2]
        box = find_face(rgb).box
        landmarks = predict_landmarks(rgb, box)
        marks = {"dlib": landmarks}
        for name in args.landmarker:
            if name != "dlib":
                marks[name] = landmarker(name).landmarks(rgb, box)
        truth = np.array([float(row["pan_deg"]), float(row["tilt_deg"])])
        pans.append(float(row["pan_deg"]))
        groups.append((row["series"], row["subject"]))
        for name, (fitter, source) in methods.items():
            if marks[source] is None:
                print(f"{row['path']}: no {source} landmarks, dlib's instead")
            t0 = time.perf_counter()
            lm = landmarks if marks[source] is None else marks[source]
            result = fitter.fit(rc.Observation.given(rgb, lm, source))
            seconds[name].append(time.perf_counter() - t0)
            errors[name].append(np.array([result.pose.yaw, result.pose.pitch]) - truth)
            nmes[name].append(result.nme)
        for name, fn in others.items():
            if fn is None:
                continue
            t0 = time.perf_counter()
            yaw, pitch = fn(landmarks, w, h)
            seconds[name].append(time.perf_counter() - t0)
            errors[name].append(np.array([yaw, pitch]) - truth)
    for name in errors:
        if errors[name]:
            summarise(name, errors[name], pans, seconds[name])
    for name, values in nmes.items():
        mean, worst = np.mean(values), np.max(values)
        print(f"{name:<18} landmark NME of the fit: mean {mean:.4f}, max {worst:.4f}")
    for name in errors:
        if errors[name]:
            yaw = np.array(errors[name])[:, 0]
            means = {g: yaw[[h == g for h in groups]].mean() for g in set(groups)}
            left = yaw - np.array([means[g] for g in groups])
            print(
                f"{name:<18} yaw MAE less each subject's mean error {np.abs(left).mean():5.2f} "
                f"(subject means {', '.join(f'{v:+.1f}' for v in sorted(means.values()))})"
            )
    if errors["eos"] and errors.get("faceset lm"):
        a, b = np.array(errors["faceset lm"])[:, 0], np.array(errors["eos"])[:, 0]
        print(f"correlation of faceset's and eos's yaw errors: {np.corrcoef(a, b)[0, 1]:.2f}")
    print("(labels are nominal: the subjects looked at wall marks, several degrees off)")


if __name__ == "__main__":
    main()

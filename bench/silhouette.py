"""Silhouette agreement of the fit on the Pointing'04 dev photos (the silhouette fitted to the
photo's head region), with the silhouette term off and on (``FitOptions.silhouette``).

For each photo (series 1, tilt 0, |pan| <= 30: the texture bench's 25) both fits' rendered
heads (the full model's skin) are compared with the photo's head region below the eye line and
above half an inter-ocular distance under the chin (the cheeks, the jaw, the sides of the neck):

- IoU of the rendered silhouette and the head region in that zone;
- the mean outline distance: the symmetric mean of the distances (in inter-ocular distances)
  from each edge pixel of one mask to the other's edge, in the zone and off the photo's border.

Two head regions: the one the fit used (GrabCut seeded by the landmark fit's silhouette; the
term is fitted to it, so this shows how far it got) and the one the texture uses (GrabCut
seeded by the fitted silhouette: for the off fit the same, for the on fit re-segmented).
Also the landmark NME, the time of the silhouette stage and the largest change of yaw or
pitch between the two fits (the stage keeps the pose: 0). ``--save DIR`` writes overlays
(red: the off fit's outline, green: the on fit's, blue: the region's edge).

Run: ``python bench/silhouette.py [--max-pan 30] [--save DIR]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from common import pointing04_rows

import faceset.fitting.silhouette as silhouette
from faceset import reconstruct as rc
from faceset.fitting.pipeline import FitOptions
from faceset.fitting.silhouette import OutlineModel, fill_holes, signed_distance
from faceset.image.io import read_image, write_image
from faceset.image.landmarks import inter_ocular
from faceset.model import load_model
from faceset.texture.segment import head_region

BORDER = 3  # px of the photo's border left out of the outline distance
CHIN_MARGIN = 0.5  # the zone ends this many iod under the chin (the collar lies lower)


def zone(landmarks: np.ndarray, shape) -> np.ndarray:
    """Below the line through the eye centres, above CHIN_MARGIN iod under the chin (landmark 8)."""
    h, w = shape
    left, right = landmarks[36:42].mean(axis=0), landmarks[42:48].mean(axis=0)
    d = right - left
    n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-6)  # image-down for an upright face
    n = n if n[1] > 0 else -n
    yy, xx = np.mgrid[0:h, 0:w]
    below = (xx - left[0]) * n[0] + (yy - left[1]) * n[1]
    chin = (landmarks[8] - left) @ n + CHIN_MARGIN * inter_ocular(landmarks)
    return (below > 0) & (below < chin)


def edges(mask: np.ndarray) -> np.ndarray:
    m = mask.astype(np.uint8)
    return (m - cv2.erode(m, np.ones((3, 3), np.uint8))).astype(bool)


def agreement(model_mask, region, landmarks) -> tuple[float, float]:
    """(IoU, mean outline distance / iod) in the zone (module docstring)."""
    z = zone(landmarks, region.shape)
    inter = (model_mask & region & z).sum()
    union = ((model_mask | region) & z).sum()
    h, w = region.shape
    off_border = np.zeros_like(z)
    off_border[BORDER : h - BORDER, BORDER : w - BORDER] = True
    keep = z & off_border
    d_model = np.abs(signed_distance(model_mask))
    d_region = np.abs(signed_distance(region))
    a = d_region[edges(model_mask) & keep]
    b = d_model[edges(region) & keep]
    distance = (a.mean() + b.mean()) / 2 if len(a) and len(b) else float("nan")
    return float(inter / max(union, 1)), float(distance / inter_ocular(landmarks))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--max-pan", type=float, default=30.0)
    parser.add_argument("--optimizer", default="lm")
    parser.add_argument("--save", type=Path, default=None)
    parser.add_argument("--weight", type=float, default=None, help="OUTLINE_WEIGHT")
    parser.add_argument("--robust", type=float, default=None, help="ROBUST_SCALE (iod)")
    parser.add_argument("--hold", type=float, default=None, help="HOLD_WEIGHT")
    parser.add_argument("--limit", type=int, default=None, help="the first N photos only")
    args = parser.parse_args()
    silhouette.OUTLINE_WEIGHT = args.weight or silhouette.OUTLINE_WEIGHT
    silhouette.ROBUST_SCALE = args.robust or silhouette.ROBUST_SCALE
    if args.hold is not None:
        silhouette.HOLD_WEIGHT = args.hold
    print(
        f"outline weight {silhouette.OUTLINE_WEIGHT}, robust scale {silhouette.ROBUST_SCALE}, "
        f"hold {silhouette.HOLD_WEIGHT}"
    )
    model = load_model("ict")
    fitters = {
        on: rc.fitter(model, FitOptions(optimizer=args.optimizer, silhouette=on))
        for on in (False, True)
    }
    skin = OutlineModel(model)
    rows = pointing04_rows((1,), args.max_pan)[: args.limit]
    table = []
    for row in rows:
        rgb = read_image(row["file"])
        off = fitters[False].fit(rc.observe(rgb))
        on = fitters[True].fit(rc.Observation.given(rgb, off.landmarks))
        masks = {}
        for name, result in (("off", off), ("on", on)):
            masks[name] = fill_holes(
                skin.renderer.render(result.vertices, result.scene).alpha > 0.5
            )
        used = head_region(rgb, off.landmarks, masks["off"])  # the region the fit used
        again = head_region(rgb, on.landmarks, masks["on"])  # the texture's, re-segmented
        iou_off, d_off = agreement(masks["off"], used, off.landmarks)
        iou_on, d_on = agreement(masks["on"], used, off.landmarks)
        iou_again, d_again = agreement(masks["on"], again, off.landmarks)
        stage = next(s for s in on.stages if s.name == "silhouette")
        turn = max(abs(off.pose.yaw - on.pose.yaw), abs(off.pose.pitch - on.pose.pitch))
        table.append(
            (iou_off, iou_on, iou_again, d_off, d_on, d_again, off.nme, on.nme, stage.seconds, turn)
        )
        print(
            f"{row['path']:<34} pan {float(row['pan_deg']):+4.0f}  IoU {iou_off:.3f} -> "
            f"{iou_on:.3f} (re-segmented {iou_again:.3f})  outline {d_off:.3f} -> {d_on:.3f} "
            f"({d_again:.3f}) iod  NME {off.nme:.4f} -> {on.nme:.4f}  matched "
            f"{stage.detail['matched']}  {stage.seconds:.2f} s"
        )
        if args.save:
            args.save.mkdir(parents=True, exist_ok=True)
            image = rgb.copy()
            image[edges(used)] = (0, 0, 255)
            image[edges(masks["off"])] = (255, 0, 0)
            image[edges(masks["on"])] = (0, 255, 0)
            write_image(args.save / Path(row["path"]).name.replace(".jpg", ".png"), image)
    t = np.array(table)
    pans = np.array([abs(float(r["pan_deg"])) for r in rows])
    m = t.mean(axis=0)
    print(
        f"{len(t)} photos (|pan| <= {args.max_pan}, {args.optimizer}): IoU below the eyes "
        f"{m[0]:.3f} -> {m[1]:.3f} (re-segmented region {m[2]:.3f}); outline distance "
        f"{m[3]:.4f} -> {m[4]:.4f} ({m[5]:.4f}) iod; landmark NME {m[6]:.4f} -> {m[7]:.4f}; "
        f"silhouette stage {m[8]:.2f} s; largest yaw or pitch change "
        f"{t[:, 9].max():.3f} deg"
    )
    for p in np.unique(pans):
        s = t[pans == p].mean(axis=0)
        print(
            f"  |pan| {p:g} ({(pans == p).sum()}): IoU {s[0]:.3f} -> {s[1]:.3f} ({s[2]:.3f}), "
            f"outline {s[3]:.4f} -> {s[4]:.4f} ({s[5]:.4f})"
        )


if __name__ == "__main__":
    main()

"""Texture fidelity on the Pointing'04 dev photos: the albedo-textured face re-rendered at the
fitted pose and light against the photo, inside the face mask (PSNR, SSIM), and the round-trip
identity distance (dlib's descriptor of the re-render vs the photo's).

Targets (issue 4): PSNR >= 30 dB, SSIM >= 0.93, identity distance <= 0.06 (a naive per-vertex
colour render measures 0.09-0.15). The round trip keeps glasses (the photo has them; reducing
them departs from the photo on purpose): the glasses column gives the detection score and,
where glasses are found, the identity distance of the texture with them reduced.

Cross-view (novel views, what a dataset shows): the texture of each photo rendered with the fit
of another photo of the same person (its geometry, pose and light; |pan| at least 30 degrees
apart) against that photo: identity distance and PSNR in its face mask. It is high in absolute
terms (two fits' geometry and light differ), and is for comparing texture settings.

``--facing MIN,FULL`` (repeatable) compares direct-view ramps (projection.MIN_FACING,
FULL_FACING) side by side on the same fits, the first being the reference of the paired
differences. Also the MLS warp time at 512x512 with 68 handles.
``--silhouette`` fits with the silhouette term (fitting/silhouette.py).
Run: ``python bench/texture.py [--optimizer lm] [--max-pan 30] [--facing 0.05,0.25 ...]
[--silhouette]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import pointing04_rows

import faceset.texture.projection as projection
from faceset import reconstruct as rc
from faceset.fitting.pipeline import FitOptions
from faceset.image.detect import NoFaceError, find_face
from faceset.image.face_mask import face_mask
from faceset.image.identity import descriptor_distance, face_descriptor
from faceset.image.io import read_image, to_uint8
from faceset.image.landmarks import predict_landmarks
from faceset.image.quality import psnr
from faceset.model import load_model
from faceset.render import make_renderer
from faceset.texture.extract import _scaled
from faceset.texture.fidelity import fidelity
from faceset.texture.mls import mls_warp

CROSS_VIEW_MIN_PAN = 30.0


def cross_view(model, fits, maps) -> np.ndarray:
    """(pairs, 2): identity distance and PSNR of texture a rendered with fit b (module doc)."""
    surfaces = model.surfaces()
    out = []
    for a, fa in enumerate(fits):
        for b, fb in enumerate(fits):
            same = fa["row"]["subject"] == fb["row"]["subject"]
            apart = abs(float(fa["row"]["pan_deg"]) - float(fb["row"]["pan_deg"]))
            if a == b or not same or apart < CROSS_VIEW_MIN_PAN:
                continue
            photo = fb["rgb"].astype(np.float32) / 255.0
            # texture a's light scale on fit b's light (the albedo's scale is a's)
            scale = maps[a].lighting.ambient[0] / fa["result"].scene.lighting.ambient[0]
            scene = fb["result"].scene.replace(lighting=_scaled(fb["result"].scene.lighting, scale))
            image = (
                make_renderer(surfaces.triangles, maps[a].texels.corner_uv)
                .render(
                    fb["result"].vertices[model.surface_indices()],
                    scene,
                    texture=maps[a].albedo,
                    supersample=2,
                    background=photo,
                )
                .image
            )
            image8 = to_uint8(image)
            try:
                marks = predict_landmarks(image8, find_face(image8).box)
            except NoFaceError:
                marks = fb["result"].landmarks
            distance = descriptor_distance(
                face_descriptor(fb["rgb"], fb["result"].landmarks), face_descriptor(image8, marks)
            )
            mask = face_mask(fb["result"].landmarks, photo.shape[:2])
            out.append((distance, psnr(image, photo, mask)))
    return np.array(out)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--optimizer", default="lm")
    parser.add_argument("--max-pan", type=float, default=30.0)
    parser.add_argument("--method", default="projection")
    parser.add_argument(
        "--facing",
        action="append",
        default=None,
        help="MIN,FULL direct-view ramp; repeat to compare",
    )
    parser.add_argument("--no-cross-view", action="store_true")
    parser.add_argument(
        "--silhouette",
        action="store_true",
        help="fit with the silhouette term (FitOptions.silhouette)",
    )
    args = parser.parse_args()
    ramps = [tuple(float(v) for v in f.split(",")) for f in args.facing or []]
    ramps = ramps or [(projection.MIN_FACING, projection.FULL_FACING)]
    model = load_model("ict")
    options = FitOptions(optimizer=args.optimizer, silhouette=args.silhouette)
    fitter = rc.fitter(model, options)
    fits = []
    for row in pointing04_rows((1,), args.max_pan):
        rgb = read_image(row["file"])
        done = rc.fit(rc.observe(rgb), model, options, prepared=fitter)
        fits.append({"row": row, "rgb": rgb, "result": done.fit, "reconstruction": done})
    summary = []
    for ramp in ramps:
        projection.MIN_FACING, projection.FULL_FACING = ramp
        print(f"direct view ramp {ramp[0]}-{ramp[1]}")
        scores, maps, reduced = [], [], []
        for fit in fits:
            rgb, result = fit["rgb"], fit["result"]
            t0 = time.perf_counter()
            kept = rc.texture(fit["reconstruction"], method=args.method, glasses=False).texture
            seconds = time.perf_counter() - t0
            f = fidelity(rgb, model, result.vertices, result.scene, kept, result.landmarks)
            glasses = rc.texture(fit["reconstruction"], method=args.method).texture
            note = f"glasses {glasses.glasses.score:.2f}"
            if glasses.glasses.detected:
                g = fidelity(rgb, model, result.vertices, result.scene, glasses, result.landmarks)
                reduced.append(g["identity_distance"])
                note += f" (found; identity reduced {g['identity_distance']:.3f})"
            scores.append((f["psnr"], f["ssim"], f["identity_distance"], seconds))
            maps.append(kept)
            print(
                f"  {fit['row']['path']:<34} PSNR {f['psnr']:5.1f}  SSIM {f['ssim']:.3f}  "
                f"identity {f['identity_distance']:.3f}  texture {seconds:.2f} s  "
                f"{note}"
            )
        s = np.array(scores)
        pans = np.array([abs(float(fit["row"]["pan_deg"])) for fit in fits])
        per_pan = ", ".join(f"|pan| {p:g}: {s[pans == p, 2].mean():.3f}" for p in np.unique(pans))
        cross = None if args.no_cross_view else cross_view(model, fits, maps)
        summary.append((ramp, s, per_pan, cross, reduced))
    silhouette = "silhouette" if args.silhouette else "no silhouette"
    setting = f"|pan| <= {args.max_pan}, {args.optimizer}, {args.method}, {silhouette}"
    reference = summary[0][3]
    for ramp, s, per_pan, cross, reduced in summary:
        psnr_, ssim_, identity, seconds = s.mean(axis=0)
        print(
            f"ramp {ramp[0]}-{ramp[1]}, {len(s)} photos ({setting}): PSNR {psnr_:.1f} dB, "
            f"SSIM {ssim_:.3f}, identity {identity:.3f} ({per_pan}), texture extraction "
            f"{seconds:.2f} s"
        )
        if reduced:
            print(
                f"  glasses found on {len(reduced)} photos: identity with them reduced "
                f"{np.mean(reduced):.3f}"
            )
        if cross is not None and len(cross):
            line = (
                f"  cross-view, {len(cross)} pairs: identity {cross[:, 0].mean():.4f}, "
                f"PSNR {cross[:, 1].mean():.2f} dB"
            )
            if cross is not reference:
                d = cross - reference
                se = d.std(axis=0) / np.sqrt(len(d))
                line += (
                    f" (vs ramp {summary[0][0][0]}-{summary[0][0][1]}: identity "
                    f"{d[:, 0].mean():+.4f} +- {se[0]:.4f}, PSNR {d[:, 1].mean():+.2f} "
                    f"+- {se[1]:.2f} dB)"
                )
            print(line)
    image = np.random.default_rng(0).random((512, 512, 3)).astype(np.float32)
    p = np.random.default_rng(1).random((68, 2)) * 512
    q = p + np.random.default_rng(2).normal(0, 5, p.shape)
    mls_warp(image, p, q, (512, 512))
    t0 = time.perf_counter()
    for _ in range(5):
        mls_warp(image, p, q, (512, 512))
    print(f"MLS rigid warp 512x512, 68 handles: {(time.perf_counter() - t0) / 5 * 1000:.0f} ms")


if __name__ == "__main__":
    main()

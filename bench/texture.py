"""Texture fidelity on the Pointing'04 dev photos: the albedo-textured face re-rendered at the
fitted pose and light against the photo, inside the face mask (PSNR, SSIM), and the round-trip
identity distance (dlib's descriptor of the re-render vs the photo's).

Targets (issue 4): PSNR >= 30 dB, SSIM >= 0.93, identity distance <= 0.06 (a naive per-vertex
colour render measures 0.09-0.15). Also the MLS warp time at 512x512 with 68 handles.
Run: ``python bench/texture.py [--optimizer lm] [--max-pan 30]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import pointing04_rows

from faceset.fitting.pipeline import FitOptions, Fitter
from faceset.image.io import read_image
from faceset.model import load_model
from faceset.texture.extract import extract_texture
from faceset.texture.fidelity import fidelity
from faceset.texture.mls import mls_warp


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--optimizer", default="lm")
    parser.add_argument("--max-pan", type=float, default=30.0)
    parser.add_argument("--method", default="projection")
    args = parser.parse_args()
    model = load_model("ict")
    fitter = Fitter(model, FitOptions(optimizer=args.optimizer))
    rows = pointing04_rows((1,), args.max_pan)
    scores = []
    for row in rows:
        rgb = read_image(row["file"])
        result = fitter.fit(rgb)
        t0 = time.perf_counter()
        maps = extract_texture(rgb, model, result.vertices, result.scene, result.landmarks,
                               result.landmark_vertices, method=args.method)  # fmt: skip
        seconds = time.perf_counter() - t0
        f = fidelity(rgb, model, result.vertices, result.scene, maps, result.landmarks)
        scores.append((f["psnr"], f["ssim"], f["identity_distance"], seconds))
        print(f"{row['path']:<34} PSNR {f['psnr']:5.1f}  SSIM {f['ssim']:.3f}  "
              f"identity {f['identity_distance']:.3f}  texture {seconds:.2f} s")  # fmt: skip
    s = np.array(scores)
    setting = f"|pan| <= {args.max_pan}, {args.optimizer}, {args.method}"
    psnr, ssim, identity, seconds = s.mean(axis=0)
    print(f"mean over {len(s)} photos ({setting}): PSNR {psnr:.1f} dB, SSIM {ssim:.3f}, "
          f"identity {identity:.3f}, texture extraction {seconds:.2f} s")  # fmt: skip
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

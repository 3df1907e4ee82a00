"""Edge antialiasing against supersampling: PSNR and kernel CPU time on a face asset.

The views are the default spec's (315: 21 poses x 15 lights) of one face asset (``--asset``:
a ``face_asset.npz`` that ``faceset make`` wrote), rendered as ``faceset make`` renders them
(the coarse mesh of the sampled grid, the asset's texture over the meshed original's
backing, cast shadows where a view gives its light) by ``Renderer.render_batch`` alone, one
numba thread: supersample s (every pixel's s x s samples shaded, box filtered), edge
antialiasing (``edge_antialiasing=s``: one sample a pixel, the s x s samples at the outline)
and one sample a pixel (the output grid's own raster, no antialiasing). Each is composited
over mid grey and compared, by PSNR over the whole image (mean and minimum over the views),
with supersample 2 (the default) and supersample 4 (the 4 x 4 reference). CPU milliseconds an
image: the median of ``--rounds`` alternating rounds.

    python bench/antialiasing.py --asset OUT/fits/NAME/face_asset.npz [--sizes 128,256]
                                 [--rounds 3] [--views N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from faceset.dataset.asset import FaceAsset
from faceset.dataset.chunk import RenderSettings, coarse_mesh, render_texture
from faceset.dataset.spec import DatasetSpec
from faceset.image.quality import psnr
from faceset.render import downsample, make_renderer, over


def variants(asset: FaceAsset, size: int, count: int | None = None):
    """name -> a function rendering the default grid's views (the first ``count``; None:
    all) at ``size``: (B, size, size, 3) over mid grey."""
    settings = RenderSettings.of(DatasetSpec.parse({"size": size}))
    views = DatasetSpec.parse({"size": size}).views()[:count]
    camera = asset.camera(size, settings.projection, settings.distance)
    scenes = [settings.scene(asset, v, camera) for v in views]
    vertices = asset.vertices({}, False)
    texture = render_texture(asset, settings.background, False)

    def render(factor: int, edges: bool):
        fine = camera.scaled(factor) if factor > 1 else camera
        lod, occluders = coarse_mesh(asset, fine)
        renderer = make_renderer(lod.triangles, lod.corner_uv, occluders=occluders)
        coarse = vertices[asset.keep[lod.representatives]]
        at = [s.replace(camera=fine) for s in scenes]

        def run():
            if edges:
                images, alpha = renderer.render_batch(
                    coarse, at, texture=texture, edge_antialiasing=factor
                )
            else:
                images, alpha = renderer.render_batch(coarse, at, texture=texture)
                images = np.stack([downsample(i, factor) for i in images])
                alpha = np.stack([downsample(a, factor) for a in alpha])
            pairs = zip(images, alpha, strict=True)
            return np.stack([over(i, a, (0.5, 0.5, 0.5)) for i, a in pairs])

        return run

    return {
        "supersample 4": render(4, False),
        "supersample 2": render(2, False),
        "edge 2": render(2, True),
        "one sample": render(1, False),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--asset", required=True)
    parser.add_argument("--sizes", default="128,256")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument(
        "--views",
        type=int,
        help="the first this many views (supersample 4 at 256 px holds about 20 MB a view)",
    )
    args = parser.parse_args()
    asset = FaceAsset.load(args.asset)
    print(f"{'size':>5} {'variant':>14} {'CPU ms':>7} {'vs ss2 dB':>14} {'vs ss4 dB':>14}")
    for size in (int(s) for s in args.sizes.split(",")):
        runs = variants(asset, size, args.views)
        images = {name: run() for name, run in runs.items()}  # compiles, and the images
        times = {name: [] for name in runs}
        for _ in range(args.rounds):
            for name, run in runs.items():
                start = time.process_time()
                run()
                times[name].append(1e3 * (time.process_time() - start) / len(images[name]))
        for name in runs:
            line = f"{size:>5} {name:>14} {statistics.median(times[name]):>7.2f}"
            for ref in ("supersample 2", "supersample 4"):
                if name == ref:
                    line += f" {'-':>14}"
                    continue
                db = [psnr(a, b) for a, b in zip(images[name], images[ref], strict=True)]
                line += f" {np.mean(db):>7.1f} ({min(db):4.1f})"
            print(line, flush=True)


if __name__ == "__main__":
    main()

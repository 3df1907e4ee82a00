"""Renders per second: single and batched, at 128, 256 and 512 pixels.

The ICT face region (or the synthetic head without ../shared) with Phong shading (one light,
specular on) and a 512x512 UV texture, random poses and lights. Run:

    python bench/render.py [--model ict] [--seconds 2] [--shadows] [--opacity]

Numba threads: the serial figures use one thread; the batched ones all of NUMBA_NUM_THREADS.
``--opacity``: batched renders with the RGB texture against the same with a fourth (opacity)
channel, side by side (the texture's opacity over the meshed original, docs/texture.md).
Targets (issue 2): >= 500 renders/s at 128x128 serial; batched >= 1.7x serial on 2 cores.
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

from faceset.geometry.projection import frame
from faceset.model import load_model
from faceset.render import make_renderer
from faceset.scene import DirectionalLight, Lighting, Pose, Scene


def scenes_for(camera, centre, count, rng, shadows=False):
    out = []
    for _ in range(count):
        light = DirectionalLight(azimuth=rng.uniform(-60, 60), elevation=rng.uniform(-30, 30))
        out.append(
            Scene(
                pose=Pose(yaw=rng.uniform(-30, 30), pitch=rng.uniform(-10, 10), translation=centre),
                camera=camera,
                lighting=Lighting(lights=(light,), specular=0.1, shadows=shadows),
            )
        )
    return out


def rate(fn, seconds):
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        count += fn()
    return count / (time.perf_counter() - start)


def side_by_side(first, second, seconds, rounds=5):
    """Median rates of the two, measured in alternating short rounds so that machine noise
    hits both alike."""
    first(), second()  # warm-up: numba compiles (or loads its cache) on the first call
    a, b = [], []
    for _ in range(rounds):
        a.append(rate(first, seconds / rounds))
        b.append(rate(second, seconds / rounds))
    return float(np.median(a)), float(np.median(b))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--model", default=None)
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--shadows", action="store_true", help="cast shadows (render/shadow.py)")
    parser.add_argument(
        "--opacity", action="store_true", help="batched RGB against RGBA textures instead"
    )
    args = parser.parse_args()
    try:
        model = load_model(args.model)
    except Exception as exc:  # noqa: BLE001 - a bench falls back to the built-in model
        print(f"({exc}; using the synthetic model)")
        model = load_model("synthetic")
    face = model.restrict("face") if "face" in model.regions else model
    vertices = face.shape()
    texture = np.random.default_rng(0).random((512, 512, 3)).astype(np.float32)
    with_opacity = np.dstack([texture, np.linspace(0, 1, 512 * 512).reshape(512, 512)])
    with_opacity = with_opacity.astype(np.float32)
    renderer = make_renderer(face.triangles, face.corner_uv)
    threads = numba.config.NUMBA_NUM_THREADS
    print(
        f"model {face.name}: {face.n_vertices} vertices, {len(face.triangles)} triangles; "
        f"Phong + specular, 512^2 UV texture{', cast shadows' if args.shadows else ''}; "
        f"numba threads: {threads}"
    )
    columns = ("rgb/s", "rgba/s") if args.opacity else ("serial/s", "batched/s")
    print(f"{'size':>6} {columns[0]:>10} {columns[1]:>10} {'ratio':>6}")
    for size in (128, 256, 512):
        camera, shift = frame(vertices, size, size)
        rng = np.random.default_rng(1)
        scenes = scenes_for(camera, shift, args.batch, rng, args.shadows)

        def serial(scenes=scenes):
            numba.set_num_threads(1)
            for s in scenes[:8]:
                renderer.render(vertices, s, texture=texture)
            return 8

        def batched(scenes=scenes, texture=texture):
            numba.set_num_threads(threads)
            renderer.render_batch(vertices, scenes, texture=texture)
            return len(scenes)

        def batched_rgba(scenes=scenes):
            return batched(scenes, with_opacity)

        first = batched if args.opacity else serial
        second = batched_rgba if args.opacity else batched
        s, b = side_by_side(first, second, args.seconds)
        print(f"{size:>6} {s:>10.0f} {b:>10.0f} {b / s:>6.2f}")


if __name__ == "__main__":
    main()

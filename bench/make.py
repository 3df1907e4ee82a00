"""faceset make: images per second end to end (render, composite, encode, labels, writes;
fitting excluded) at 128 and 256 pixels, in process, with 2 worker processes and with Ray,
and the peak memory of runs of growing size (streamed writes keep it flat).

The photo is the demo photo (skimage's astronaut), fitted once; every run reuses that fit.
Prints a table: images/s over the whole run (start-up of the engine included) and in the
steady state (from a quarter of the chunks on), the CPU milliseconds an image takes in the
steady state (in process: on a machine shared with other work, far steadier than the rates),
and the time a 100,000-image run would take (start-up plus 100,000 images at the steady rate).
``--base DIR`` runs every setting from that source tree too, right before this checkout's.

    python bench/make.py [--images 4096] [--engines inprocess,local2,ray]
                         [--settings 128:1:png,128:1:jpg,128:2:png,256:2:png] [--no-memory]
                         [--backgrounds photo,original,original+relit] [--base DIR]

``--settings``: size:supersample:format, with ``:edge`` for edge antialiasing (spec
``antialiasing: edge``; printed as supersample ``2e``; not run from a base tree).
``--backgrounds``: the background types to measure side by side (``+relit``: relit by each
view's light; every random view has its own pose, the worst case for a relit original's one
normal render per pose).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CHILD = r"""
import json, resource, sys, time
from pathlib import Path
from faceset.dataset.make import make_dataset
from faceset.dataset.spec import DatasetSpec
from faceset.model.store import load_model
args = json.loads(sys.argv[1])
spec = DatasetSpec.parse(args["spec"])
marks = []  # (seconds, CPU seconds, images done) as chunks arrive: steady leaves start-up out
progress = lambda done, total: marks.append((time.perf_counter(), time.process_time(), done))
report = make_dataset(args["photo"], args["out"], spec, load_model(), engine=args["engine"],
                      workers=args["workers"], quiet=True, progress=progress)
(t0, c0, n0), (t1, c1, n1) = marks[len(marks) // 4], marks[-1]
print(json.dumps({"images": report.rendered, "seconds": report.render_seconds,
                  "steady": (n1 - n0) / max(t1 - t0, 1e-9),
                  "steady_cpu_ms": 1e3 * (c1 - c0) / max(n1 - n0, 1),
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def spec_for(
    size: int,
    images: int,
    supersample: int,
    fmt: str = "png",
    background: str = "photo",
    antialiasing: str = "supersample",
) -> dict:
    # random views: as many as asked, every one a different pose and light
    kind, _, relit = background.partition("+")
    edge = {"antialiasing": "edge"} if antialiasing == "edge" else {}  # a base may not know it
    return {
        **edge,
        "size": size,
        "supersample": supersample,
        "format": fmt,
        "poses": {"yaw": 0, "pitch": 0},
        "lights": {"azimuth": 0, "elevation": 0},
        "random": {"count": images - 1},
        "fit": {"optimizer": "lm"},
        "background": {"type": kind, "relit": relit == "relit"},
    }


def run(photo: Path, fits: Path, spec: dict, engine: str, workers: int, tree: Path = REPO) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        shutil.copytree(fits, out / "fits")
        args = {
            "photo": str(photo),
            "out": str(out),
            "spec": spec,
            "engine": engine,
            "workers": workers,
        }
        done = subprocess.run(
            [sys.executable, "-c", CHILD, json.dumps(args)],
            check=True,
            capture_output=True,
            text=True,
            env=dict(os.environ, PYTHONPATH=str(tree / "src")),
        )
        return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=4096)
    parser.add_argument("--engines", default="inprocess,local2,ray")
    parser.add_argument(
        "--settings",
        default="128:1:png,128:1:jpg,128:2:png,256:2:png",
        help="size:supersample:format[:edge], comma-separated (edge: edge antialiasing)",
    )
    parser.add_argument(
        "--backgrounds",
        default="photo",
        help="background types, comma-separated (photo, original, +relit)",
    )
    parser.add_argument(
        "--base",
        type=Path,
        help="also run every setting from this source tree, alternating with this checkout",
    )
    parser.add_argument(
        "--memory",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also measure peak memory against run length",
    )
    args = parser.parse_args()
    import skimage.data

    from faceset.image.io import write_image

    work = Path(tempfile.mkdtemp())
    photo = write_image(work / "astronaut.png", skimage.data.astronaut())
    print("fitting the demo photo once ...", flush=True)
    first = run_fit(photo, work)
    engines = {"inprocess": ("local", 1), "local2": ("local", 2), "ray": ("ray", 2)}
    chosen = [e for e in args.engines.split(",") if e]
    trees = [("this", REPO)] if args.base is None else [("base", args.base), ("this", REPO)]
    print(
        f"{'size':>5} {'ss':>3} {'format':>6} {'background':>15} {'engine':>10} {'tree':>5} "
        f"{'images':>7} {'img/s':>8} {'steady':>8} {'cpu ms':>7} {'peak MB':>8} "
        f"{'100k images':>12}"
    )
    runs = [
        (s, b, e)
        for s in args.settings.split(",")
        for b in args.backgrounds.split(",")
        for e in chosen
    ]
    for setting, background, name in runs:
        size, supersample, fmt, *edge = setting.split(":")
        antialiasing = "edge" if edge == ["edge"] else "supersample"
        spec = spec_for(int(size), args.images, int(supersample), fmt, background, antialiasing)
        engine, workers = engines[name]
        for tree_name, tree in trees:
            if edge and tree_name == "base":
                continue  # the base tree may have no edge antialiasing
            r = run(photo, first, spec, engine, workers, tree)
            rate, steady = r["images"] / r["seconds"], r["steady"]
            startup = max(r["seconds"] - r["images"] / steady, 0.0)
            hundred_k = (startup + 100_000 / steady) / 60
            # CPU time an image in the steady state: this process's, so in process only
            cpu = f"{r['steady_cpu_ms']:>7.2f}" if workers == 1 and engine == "local" else "      -"
            shown = supersample + "e" * bool(edge)
            print(
                f"{size:>5} {shown:>3} {fmt:>6} {background:>15} {name:>10} "
                f"{tree_name:>5} {r['images']:>7} {rate:>8.0f} {steady:>8.0f} {cpu} "
                f"{r['peak_mb']:>8.0f} {hundred_k:>9.1f} min",
                flush=True,
            )
    if not args.memory:
        shutil.rmtree(work)
        return
    print("memory against run length (in process, 128 px):")
    for images in (args.images // 4, args.images, 4 * args.images):
        r = run(photo, first, spec_for(128, images, 2), "local", 1)
        print(f"  {images:>7} images: peak {r['peak_mb']:.0f} MB")
    shutil.rmtree(work)


def run_fit(photo: Path, work: Path) -> Path:
    """Fit the photo with one tiny run; its fits/ folder is reused by every measured run."""
    out = work / "fitted"
    args = {
        "photo": str(photo),
        "out": str(out),
        "spec": spec_for(128, 1, 1),
        "engine": "local",
        "workers": 1,
    }
    subprocess.run([sys.executable, "-c", CHILD, json.dumps(args)], check=True, capture_output=True)
    return out / "fits"


if __name__ == "__main__":
    main()

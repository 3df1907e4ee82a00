"""dlib's identity figures on the base views of ``bench/validate.py`` outputs, side by side.

    python bench/identity.py --set pointing04|yaleb RUN [RUN ...]

``RUN``: a ``bench/validate.py --out`` (an eigenfaces-only run is enough: its synthetic images
are there). For each, over the controlled base views (no jitter) of the set: the share within
0.6 (dlib's same-person threshold) of the input photo, and the pose- or light-matched distance
ratio d(synthetic view at p, real photo at p) / d(input photo, real photo at p), overall and
per bin: the figures of validate's identity preservation (docs/validation.md), in minutes
instead of a full run's dlib descriptors of every image. The real photos' descriptors are
computed once for all runs, so a paired comparison (``--fits-from``) differs only in its views.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from common import shared_dir
from validate import SETS


def dlib_figures(name: str, runs: list[Path]) -> None:
    from faceset.validate.experiment import identity_preservation, real_faces, synthetic_faces
    from faceset.validate.labels import bin_order, read_labels, split

    data = shared_dir() / "data" / SETS[name]
    images, factor = read_labels(data / "labels.csv", data)
    splits = split(images, factor)
    real = real_faces(splits, factor, quiet=True, embed=True)
    for run in runs:
        base_views = synthetic_faces(
            run / name / "synthetic/controlled",
            factor,
            quiet=True,
            embed=True,
            kinds=("controlled",),
        )
        figures = identity_preservation(factor, splits, real, base_views)
        within, ratio = figures["within_same_person"], figures["matched_ratio"]
        print(
            f"{run}: {within['overall'][2]:.1%} within 0.6, matched ratio {ratio['overall'][0]:.3f}"
        )
        for b in sorted((b for b in within if b != "overall"), key=bin_order):
            print(f"  {b:8s} {within[b][2]:.2f}  {ratio[b][0]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", choices=sorted(SETS), required=True)
    parser.add_argument("runs", type=Path, nargs="+", metavar="RUN")
    args = parser.parse_args()
    dlib_figures(args.set, args.runs)


if __name__ == "__main__":
    main()

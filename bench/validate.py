"""faceset validate on the development data: Extended Yale B (light) and Pointing'04 (pose).

Writes each run's report, plots and results.json under ``bench-out/validate/<set>/`` and prints
the overall table; docs/validation.md holds the measured figures.

    python bench/validate.py [--sets pointing04,yaleb] [--spec FILE] [--fits-from DIR]

``--fits-from`` an earlier run's output folder: its fits are copied in first, so the run renders
the same fits with this run's spec (fits whose options the spec changes are made again; fits
of an older face-asset format are re-textured, not fitted again: docs/dataset.md). That
is a paired comparison: the draw of the fits, which moves Extended Yale B by up to 29 of 630
probes, does not enter the difference (docs/validation.md).

The figures depend on the package versions (each report lists them): ``bench/constraints.txt``
holds the ones docs/validation.md was measured with.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from common import REPO, shared_dir

SETS = {"pointing04": "pointing04-dev", "yaleb": "yaleb-dev"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", default="pointing04,yaleb")
    parser.add_argument("--out", type=Path, default=REPO / "bench-out" / "validate")
    parser.add_argument(
        "--recognisers",
        metavar="LIST",
        help="passed to validate (default: both; eigenfaces alone skips "
        "dlib's descriptors, several times faster)",
    )
    parser.add_argument("--spec", type=Path, help="passed to validate")
    parser.add_argument(
        "--fits-from",
        type=Path,
        metavar="DIR",
        help="an earlier run's --out: its fits, this run's spec",
    )
    args = parser.parse_args()
    data = shared_dir() / "data"
    for name in args.sets.split(","):
        root = data / SETS[name]
        out = args.out / name
        print(f"== {name}: {root}", flush=True)
        if args.fits_from is not None:
            copy_fits(args.fits_from / name, out)
        chosen = ["--recognisers", args.recognisers] if args.recognisers else []
        chosen += ["--spec", str(args.spec)] if args.spec else []
        subprocess.run(
            [
                sys.executable,
                "-m",
                "faceset.cli",
                "-q",
                "validate",
                "--real",
                str(root),
                "--labels",
                str(root / "labels.csv"),
                "-o",
                str(out),
                *chosen,
            ],
            check=True,
        )
        print((out / "report.md").read_text())


def copy_fits(source: Path, out: Path) -> None:
    """The fits of an earlier run's ``source`` folder into a new run's ``out`` (validate
    serves both synthetic sets from the controlled set's fits)."""
    fits, target = source / "synthetic/controlled/fits", out / "synthetic/controlled/fits"
    if not fits.is_dir():
        sys.exit(f"--fits-from: {source} holds no fits (no {fits})")
    if out.exists():
        sys.exit(f"--fits-from: {out} exists; a paired run needs a new --out")
    shutil.copytree(fits, target)


if __name__ == "__main__":
    main()

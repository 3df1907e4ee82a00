"""faceset validate on the development data: Extended Yale B (light) and Pointing'04 (pose).

Writes each run's report, plots and results.json under ``bench-out/validate/<set>/`` and prints
the overall table; docs/validation.md holds the measured figures.

    python bench/validate.py [--sets pointing04,yaleb]

The figures depend on the package versions (each report lists them): ``bench/constraints.txt``
holds the ones docs/validation.md was measured with.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from common import REPO, shared_dir

SETS = {"pointing04": "pointing04-dev", "yaleb": "yaleb-dev"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", default="pointing04,yaleb")
    parser.add_argument("--out", type=Path, default=REPO / "bench-out" / "validate")
    parser.add_argument("--recognisers", metavar="LIST",
                        help="passed to validate (default: both; eigenfaces alone skips "
                        "dlib's descriptors, several times faster)")  # fmt: skip
    args = parser.parse_args()
    data = shared_dir() / "data"
    for name in args.sets.split(","):
        root = data / SETS[name]
        out = args.out / name
        print(f"== {name}: {root}", flush=True)
        chosen = ["--recognisers", args.recognisers] if args.recognisers else []
        subprocess.run([sys.executable, "-m", "faceset.cli", "-q", "validate", "--real",
                        str(root), "--labels", str(root / "labels.csv"), "-o", str(out),
                        *chosen], check=True)  # fmt: skip
        print((out / "report.md").read_text())


if __name__ == "__main__":
    main()

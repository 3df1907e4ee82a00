"""faceset validate on the development data: Extended Yale B (light) and Pointing'04 (pose).

Writes each run's report, plots and results.json under ``bench-out/validate/<set>/`` and prints
the overall table; docs/validation.md holds the measured figures.

    python bench/validate.py [--sets pointing04,yaleb] [--draws 3] [--spec FILE]
                             [--candidates A.yaml,B.yaml] [--variant NAME] [--fits-from DIR]
    python bench/validate.py --sets pointing04 --draws 1 --first-draw K --out DIR_K  (each K)
    python bench/validate.py --sets pointing04 --join DIR_0,DIR_1,DIR_2 --out DIR

``--first-draw`` and ``--join``: draws made by separate runs (in parallel: each draw its own
process), joined into one report of all of them (their real images are the same).

Every figure is the mean and spread over ``--draws`` independent draws (fit and view seeds),
for all identities and for each half of them (validate's halves: the sorted identities taken
alternately).

``--candidates`` several specs: each is run (with the same draws), and a setting is chosen on
one half and reported on the other, both ways: for each half, the candidate with the highest
mean eigenfaces gap closed (overall) there, and its figures on the other half. A setting
tuned to a few people shows as such: its chosen half's figure above the other's.

``--fits-from`` an earlier run's output folder: its fits are copied in first (each draw's), so
the run renders the same fits with this run's spec: a paired comparison, which the draw of the
fits does not enter.

The figures depend on the package versions (each report lists them): ``bench/constraints.txt``
holds the ones docs/validation.md was measured with.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

from common import REPO, shared_dir

SETS = {"pointing04": "pointing04-dev", "yaleb": "yaleb-dev"}
HALVES = ("A", "B")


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
    parser.add_argument("--draws", type=int, default=3, help="passed to validate")
    parser.add_argument("--first-draw", type=int, default=0, help="passed to validate")
    parser.add_argument(
        "--join",
        metavar="LIST",
        help="earlier runs' --out folders (of other draws): one report of all their draws",
    )
    parser.add_argument("--variant", metavar="LIST", help="passed to validate (a labelled row)")
    parser.add_argument("--spec", type=Path, help="passed to validate")
    parser.add_argument(
        "--candidates",
        metavar="LIST",
        help="spec files, comma-separated: chosen on one half, reported on the other",
    )
    parser.add_argument(
        "--fits-from",
        type=Path,
        metavar="DIR",
        help="an earlier run's --out: its fits, this run's spec",
    )
    args = parser.parse_args()
    if args.candidates and args.spec:
        sys.exit("give --spec or --candidates, not both")
    if args.join:
        for name in args.sets.split(","):
            join([Path(d) / name for d in args.join.split(",")], args.out / name)
        return
    data = shared_dir() / "data"
    candidates = [Path(c) for c in args.candidates.split(",")] if args.candidates else [args.spec]
    for name in args.sets.split(","):
        root = data / SETS[name]
        runs = {}
        for spec in candidates:
            out = args.out / name / (spec.stem if args.candidates else "")
            print(f"== {name}: {root}" + (f", candidate {spec}" if args.candidates else ""))
            if args.fits_from is not None:
                copy_fits(args.fits_from / name, out)
            validate(root, out, args, spec)
            print((out / "report.md").read_text(), flush=True)
            runs[spec.stem if spec else "defaults"] = json.loads((out / "results.json").read_text())
        if args.candidates:
            print(choice_table(runs), flush=True)


def validate(root: Path, out: Path, args, spec: Path | None) -> None:
    chosen = ["--recognisers", args.recognisers] if args.recognisers else []
    chosen += ["--spec", str(spec)] if spec else []
    chosen += ["--variant", args.variant] if args.variant else []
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
            "--draws",
            str(args.draws),
            "--first-draw",
            str(args.first_draw),
            *chosen,
        ],
        check=True,
    )


def join(folders: list[Path], out: Path) -> None:
    """One report in ``out`` of the draws of the runs in ``folders`` (validate's
    join_runs); the plots and the figures are of all the draws."""
    from faceset.validate.experiment import join_runs
    from faceset.validate.report import write_report

    runs = [json.loads((f / "results.json").read_text()) for f in folders]
    joined = join_runs(runs)
    joined["joined_from"] = [str(f) for f in folders]
    print(write_report(joined, out).read_text(), flush=True)


def _gap(results: dict, part: str) -> tuple[float, float]:
    entry = results["summary"]["parts"][part]["eigenfaces"]["gap_closed"]["overall"]
    return entry[0], entry[1]


def choose(runs: dict[str, dict]) -> dict[str, tuple[str, tuple[float, float]]]:
    """Per half, the candidate with the highest mean eigenfaces gap closed there, and its
    gap closed (mean, spread) on the other half: {chosen-on half: (candidate, figure)}."""
    out = {}
    for on, other in (HALVES, HALVES[::-1]):
        best = max(runs, key=lambda name: _gap(runs[name], on)[0])
        out[on] = (best, _gap(runs[best], other))
    return out


def choice_table(runs: dict[str, dict]) -> str:
    lines = [
        "| candidate | gap closed, half A | gap closed, half B |",
        "|---|---|---|",
    ]
    for name, results in runs.items():
        cells = [f"{100 * m:.1f} ± {100 * s:.1f}%" for m, s in (_gap(results, h) for h in HALVES)]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    for on, (best, (mean, spread)) in choose(runs).items():
        other = HALVES[1 - HALVES.index(on)]
        figure = f"{100 * mean:.1f} ± {100 * spread:.1f}%"
        lines.append(f"\nchosen on half {on}: {best}; on half {other}: {figure}")
    return "\n".join(lines)


def copy_fits(source: Path, out: Path) -> None:
    """The fits of an earlier run's ``source`` folder into a new run's ``out``, draw by draw
    (validate serves both synthetic sets from the controlled set's fits)."""
    draws = sorted(source.glob("draw*/synthetic/controlled/fits"))
    if not draws:
        sys.exit(f"--fits-from: {source} holds no fits (no draw*/synthetic/controlled/fits)")
    if out.exists():
        sys.exit(f"--fits-from: {out} exists; a paired run needs a new --out")
    for fits in draws:
        shutil.copytree(fits, out / fits.relative_to(source))


if __name__ == "__main__":
    main()

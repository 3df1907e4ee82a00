"""Shared helpers of the bench scripts: where the development data is, the landmarker choice."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def shared_dir() -> Path:
    """``../shared`` beside the checkout, or exit with a clear message."""
    for parent in REPO.parents:
        candidate = parent / "shared"
        if (candidate / "data").is_dir():
            return candidate
    sys.exit("this benchmark needs ../shared/data (the development photos); it is not here")


def pointing04_rows(series: tuple[int, ...] = (1,), max_pan: float = 45.0) -> list[dict]:
    """Pointing'04 dev images with tilt 0 and |pan| <= max_pan."""
    root = shared_dir() / "data" / "pointing04-dev"
    rows = []
    for row in csv.DictReader((root / "labels.csv").read_text().splitlines()):
        wanted = int(row["series"]) in series and float(row["tilt_deg"]) == 0
        if wanted and abs(float(row["pan_deg"])) <= max_pan:
            row["file"] = str(root / row["path"])
            rows.append(row)
    return rows


def add_landmarker_argument(parser, anchors: str) -> None:
    """``--landmarker NAME ...``: faceset's fast path with each of its landmarkers (the
    ``anchors``, named in the help, keep dlib's)."""
    from faceset.image.registry import landmarker_names

    parser.add_argument(
        "--landmarker",
        nargs="+",
        default=["dlib"],
        choices=landmarker_names(),
        help=f"faceset's fast path with each ({anchors}: dlib's)",
    )


def fast_path_name(landmarker: str) -> str:
    """The printed name of faceset's fast path with ``landmarker``."""
    return "faceset lm" if landmarker == "dlib" else f"faceset lm {landmarker}"

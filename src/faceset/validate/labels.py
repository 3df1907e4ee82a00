"""A labelled set of real photos: which image shows whom under which pose or light, which one
is each person's single input photo, and the pose or light bins accuracies are reported in.

The labels CSV names its columns as faceset does (``file_name``, ``identity``, ``yaw``,
``pitch``, ``light_azimuth``, ``light_elevation``) or as the development data do (``path``,
``subject``, ``pan_deg``, ``tilt_deg``, ``light_azimuth_deg``, ``light_elevation_deg``,
``is_ambient``, and a face box as ``face_center_x/y``, ``face_width/height``).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import FacesetError

ALIASES = {
    "path": ("file_name", "path", "file"),
    "identity": ("identity", "subject", "person"),
    "yaw": ("yaw", "pan_deg", "pan"),
    "pitch": ("pitch", "tilt_deg", "tilt"),
    "light_azimuth": ("light_azimuth", "light_azimuth_deg"),
    "light_elevation": ("light_elevation", "light_elevation_deg"),
    "ambient": ("is_ambient", "ambient_only"),
}
BOX = ("face_center_x", "face_center_y", "face_width", "face_height")
POSE_BIN = 15.0  # degrees of |yaw| per pose bin
LIGHT_BIN = 20.0  # degrees of |azimuth| per light bin


@dataclass(frozen=True)
class RealImage:
    path: Path
    identity: str
    yaw: float = 0.0
    pitch: float = 0.0
    light_azimuth: float = 0.0
    light_elevation: float = 0.0
    box: tuple[float, float, float, float] | None = None  # x, y, w, h
    ambient_only: bool = False  # lit by the room alone (Extended Yale B's "Ambient" images)

    def condition(self, factor: str) -> tuple[float, float]:
        if factor == "pose":
            return (self.yaw, self.pitch)
        return (self.light_azimuth, self.light_elevation)


def _column(header: list[str], name: str) -> str | None:
    return next((c for c in ALIASES[name] if c in header), None)


def read_labels(labels: str | Path, root: str | Path) -> tuple[list[RealImage], str]:
    """The labelled images (ambient-only ones flagged: they are neither inputs nor tests, they
    measure the database's ambient light) and the factor they vary: ``"pose"`` or
    ``"light"``."""
    labels, root = Path(labels), Path(root)
    try:
        with open(labels, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        raise FacesetError(f"cannot read labels {labels}: {exc.strerror}") from None
    if not rows:
        raise FacesetError(f"{labels} has no rows")
    header = list(rows[0])
    columns = {name: _column(header, name) for name in ALIASES}
    for required in ("path", "identity"):
        if columns[required] is None:
            raise FacesetError(
                f"{labels}: no {required} column (one of {', '.join(ALIASES[required])})"
            )
    has_pose = columns["yaw"] is not None
    has_light = columns["light_azimuth"] is not None
    if has_pose == has_light:
        raise FacesetError(
            f"{labels}: give either pose columns (yaw, pitch) or light columns "
            "(light_azimuth, light_elevation), not both or neither"
        )
    images = []
    for i, row in enumerate(rows, start=2):
        ambient_only = bool(columns["ambient"]) and row[columns["ambient"]].strip() in (
            "1",
            "true",
            "True",
        )

        def number(name, row=row, i=i):
            column = columns[name]
            if column is None or row[column] in ("", None):
                return 0.0
            try:
                value = float(row[column])
            except ValueError:
                raise FacesetError(f"{labels} line {i}: {column} is not a number") from None
            if not math.isfinite(value):
                raise FacesetError(f"{labels} line {i}: {column} is not finite")
            return value

        box = None
        if all(c in header for c in BOX) and all(row[c] for c in BOX):
            cx, cy, w, h = (float(row[c]) for c in BOX)
            box = (cx - w / 2, cy - h / 2, w, h)
        path = root / row[columns["path"]]
        if not path.is_file():
            raise FacesetError(f"{labels} line {i}: {path} does not exist")
        images.append(
            RealImage(
                path,
                row[columns["identity"]],
                number("yaw"),
                number("pitch"),
                number("light_azimuth"),
                number("light_elevation"),
                box,
                ambient_only,
            )
        )
    return images, "pose" if has_pose else "light"


def split(
    images: list[RealImage], factor: str, max_yaw: float = 45.0, max_pitch: float = 30.0
) -> dict[str, tuple[RealImage, list[RealImage]]]:
    """Per identity: the input photo (the most frontal: the smallest pose or light angle, the
    first of ties) and the test images (all others; for poses within the yaw and pitch
    limits). The input is never a test image; ambient-only images are neither."""
    out = {}
    for identity in sorted({im.identity for im in images}):
        own = [im for im in images if im.identity == identity and not im.ambient_only]
        frontal = min(own, key=lambda im: sum(a * a for a in im.condition(factor)))
        tests = [im for im in own if im is not frontal]
        if factor == "pose":
            tests = [im for im in tests if abs(im.yaw) <= max_yaw and abs(im.pitch) <= max_pitch]
        out[identity] = (frontal, tests)
    return out


def condition_bin(factor: str, value: tuple[float, float]) -> str:
    """The reporting bin of a condition: |yaw| for poses, |light azimuth| for lights."""
    width = POSE_BIN if factor == "pose" else LIGHT_BIN
    a = abs(value[0])
    if a < 1e-9:
        return "0"
    lo = math.floor((a - 1e-9) / width) * width
    return f"{lo:g}-{lo + width:g}"


def bin_order(label: str) -> float:
    return float(label.split("-")[0]) + (0.5 if "-" in label else 0.0)

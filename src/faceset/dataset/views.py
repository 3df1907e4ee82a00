"""What to render: the list of views (head pose, light direction, expression) of a dataset.

Four ways to make views, as in the dissertation's experiments:

- **grid**: every combination of yaw x pitch x roll and light azimuth x elevation values
  (poses of Fig 5.11, lights of Fig 5.10);
- **controlled**: explicit views, one per row of a CSV (a database's camera and flash
  positions, sec 6.4.2);
- **random** ("uncontrolled", sec 6.4.2): uniform within ranges, from a seed;
- **jitter** clusters: each view plus N small random offsets (Fig 5.17);

and each of them under every expression of the spec (neutral, presets such as ``smile``,
explicit blendshape weights, or ``photo``: the expression fitted to the photo). Angles are
degrees with the signs of docs/design.md.

A view that gives no light direction (a controlled row without light columns, a grid or random
range of ``null`` lights) is lit **as photographed**: by the light fitted to its identity's
photo (dataset/chunk.py ``view_scene``), the studio's lamp staying where it was while the head
turns.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..model.data import presets

POSE_COLUMNS = ("yaw", "pitch", "roll")
LIGHT_COLUMNS = ("light_azimuth", "light_elevation")
OPTIONAL_COLUMNS = ("ambient", "intensity")
VIEW_COLUMNS = POSE_COLUMNS + LIGHT_COLUMNS + OPTIONAL_COLUMNS

# Expression presets as weights of ARKit-named blendshapes (the ICT-FaceKit names), from the
# model data files (model/data/default.json): a spec's presets are read before its model.
PRESETS: dict[str, dict[str, float]] = presets()
# The expression fitted to the photo (each identity its own weights): the face as photographed.
PHOTOGRAPHED = "photo"


@dataclass(frozen=True)
class Expression:
    """A named set of blendshape weights (empty: neutral), or with ``photographed`` the
    expression fitted to each identity's photo (``"photo"``; its weights are the asset's).

    The texture is sampled from the photo on the fitted mesh, expression and all. Where the
    fitted expression partly stands in for the identity's shape (68 landmarks leave the two
    mixed: a fit can give a wide eye or a one-sided smile to a face that does neither), the
    neutral mesh drags the photo's lips and eyelids with it: a ghost of the
    upper lip on the philtrum and dark folds under the eyes. ``photo`` renders the face as
    photographed, as a database's other images of the person show it."""

    name: str = "neutral"
    weights: tuple[tuple[str, float], ...] = ()
    photographed: bool = False

    @classmethod
    def parse(cls, item) -> Expression:
        """A preset name (``"smile"``), ``"name:weight"`` (a preset scaled, or one blendshape:
        ``"jawOpen:0.7"``), a mapping ``{"name": ..., "weights": {blendshape: w}}``, or
        ``"photo"`` (the fitted expression)."""
        if isinstance(item, Expression):
            return item
        if isinstance(item, dict):
            unknown = set(item) - {"name", "weights"}
            if unknown:
                raise ParameterError(
                    f"expression: unknown key {sorted(unknown)[0]!r} (expected name, weights)"
                )
            name = str(item.get("name", "custom"))
            weights = item.get("weights", PRESETS.get(name))
            if not isinstance(weights, dict):
                raise ParameterError(f"expression {name!r} needs weights {{blendshape: w}}")
            return cls(
                name,
                tuple((str(k), _number(v, f"weight of {k}")) for k, v in sorted(weights.items())),
            )
        text = str(item).strip()
        if text == PHOTOGRAPHED:
            return cls(PHOTOGRAPHED, (), photographed=True)
        name, _, scale_text = text.partition(":")
        if name == PHOTOGRAPHED:
            raise ParameterError(f"expression {text!r}: {PHOTOGRAPHED!r} takes no weight")
        scale = _number(scale_text, f"expression {text!r}") if scale_text else 1.0
        if name in PRESETS:
            weights = {k: v * scale for k, v in PRESETS[name].items()}
            return cls(text if scale_text else name, tuple(sorted(weights.items())))
        if scale_text:
            return cls(text, ((name, scale),))
        presets = ", ".join([*PRESETS, PHOTOGRAPHED])
        raise ParameterError(
            f"unknown expression {name!r}: use a preset ({presets}), "
            "'blendshape:weight' or a mapping"
        )

    def check(self, blendshapes: Sequence[str]) -> None:
        """Raise if the model lacks a blendshape this expression needs."""
        missing = [k for k, _ in self.weights if k not in blendshapes]
        if missing:
            raise ParameterError(
                f"expression {self.name!r} needs blendshape(s) "
                f"{', '.join(missing)}, which this model lacks"
            )


@dataclass(frozen=True)
class View:
    """One image to render: absolute head pose and light direction (degrees; a light of
    None, both angles: the photo's fitted light, ``as_photographed``; one angle given, the
    other is 0), optional ambient and
    directional intensity (None: the fitted light's), an expression, and where the view came
    from (``kind``: grid, controlled, random, jitter; ``group``: the index of the base view a
    jitter view surrounds)."""

    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0
    light_azimuth: float | None = None
    light_elevation: float | None = None
    ambient: float | None = None
    intensity: float | None = None
    expression: Expression = field(default_factory=Expression)
    kind: str = "grid"
    group: int = -1

    def __post_init__(self):
        if (self.light_azimuth is None) != (self.light_elevation is None):  # one angle given:
            for name in LIGHT_COLUMNS:  # a light is given, the other angle 0
                if getattr(self, name) is None:
                    object.__setattr__(self, name, 0.0)
        for name in POSE_COLUMNS + LIGHT_COLUMNS:
            if getattr(self, name) is not None and not math.isfinite(getattr(self, name)):
                raise ParameterError(f"view {name} must be a finite number")
        if abs(self.yaw) > 90 or abs(self.pitch) > 90:
            raise ParameterError(
                f"view yaw and pitch must be within +-90 degrees, got "
                f"yaw {self.yaw:g}, pitch {self.pitch:g}"
            )
        if self.light_elevation is not None and abs(self.light_elevation) > 90:
            raise ParameterError(
                f"light elevation must be within +-90, got {self.light_elevation:g}"
            )
        for name in OPTIONAL_COLUMNS:
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ParameterError(f"view {name} must be >= 0, got {value}")

    @property
    def as_photographed(self) -> bool:
        """Is the view lit by its photo's fitted light (no light direction given)?"""
        return self.light_azimuth is None


def _number(value, what: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{what}: expected a number, got {repr(value)[:40]}") from None
    if not math.isfinite(number):
        raise ParameterError(f"{what}: expected a finite number, got {repr(value)[:40]}")
    return number


def values(item, what: str) -> list[float | None]:
    """Grid values from a number, a list of numbers or ``{min, max, step}`` (both ends
    included when the step divides the range); ``None`` (a light's: as photographed) is the
    one value None."""
    if item is None:
        return [None]
    if isinstance(item, dict):
        unknown = set(item) - {"min", "max", "step"}
        if unknown or not {"min", "max"} <= set(item):
            raise ParameterError(f"{what}: a range needs min, max and optionally step")
        lo, hi = _number(item["min"], f"{what} min"), _number(item["max"], f"{what} max")
        step = _number(item.get("step", hi - lo or 1.0), f"{what} step")
        if hi < lo:
            raise ParameterError(f"{what}: max {hi:g} is below min {lo:g}")
        if step <= 0:
            raise ParameterError(f"{what}: step must be positive, got {step:g}")
        count = int(math.floor((hi - lo) / step + 1e-9)) + 1
        return [round(lo + i * step, 9) for i in range(count)]
    if isinstance(item, list | tuple):
        if not item:
            raise ParameterError(f"{what}: an empty list of values")
        return [_number(v, what) for v in item]
    return [_number(item, what)]


def span(item, what: str) -> tuple[float, float] | None:
    """A random range from ``[lo, hi]``, ``{min, max}`` or a single number (fixed); ``None``
    (a light's: as photographed) stays None."""
    if item is None:
        return None
    if isinstance(item, dict):
        item = [item.get("min"), item.get("max")]
    if isinstance(item, list | tuple):
        if len(item) != 2:
            raise ParameterError(f"{what}: a random range is [low, high]")
        lo, hi = _number(item[0], f"{what} low"), _number(item[1], f"{what} high")
        if hi < lo:
            raise ParameterError(f"{what}: high {hi:g} is below low {lo:g}")
        return lo, hi
    value = _number(item, what)
    return value, value


def grid_views(
    yaw: Iterable[float],
    pitch: Iterable[float],
    roll: Iterable[float],
    azimuth: Iterable[float],
    elevation: Iterable[float],
) -> list[View]:
    """Every pose of yaw x pitch x roll under every light of azimuth x elevation."""
    return [
        View(y, p, r, a, e, kind="grid")
        for y in yaw
        for p in pitch
        for r in roll
        for a in azimuth
        for e in elevation
    ]


def random_views(count: int, ranges: dict[str, tuple[float, float]], seed: int) -> list[View]:
    """``count`` views uniform within ``ranges`` (keys yaw, pitch, roll, light_azimuth,
    light_elevation; missing pose keys stay 0; light ranges missing or None: lit as
    photographed), reproducible from ``seed``."""
    rng = np.random.default_rng([seed, 0x5EED])
    columns = POSE_COLUMNS + LIGHT_COLUMNS
    lit = all(ranges.get(c) is not None for c in LIGHT_COLUMNS)
    draws = {
        c: rng.uniform(*(ranges.get(c) or (0.0, 0.0)), size=count)
        for c in columns  # every column drawn: a seed gives the same poses either way
    }
    drawn = columns if lit else POSE_COLUMNS
    return [
        View(**{c: round(float(draws[c][i]), 3) for c in drawn}, kind="random")
        for i in range(count)
    ]


def jittered(views: Sequence[View], count: int, degrees: float, seed: int) -> list[View]:
    """Each view followed by ``count`` views offset by up to +-``degrees`` in yaw, pitch and
    roll (uniform), the cluster of Fig 5.17; the offsets are reproducible from ``seed``."""
    if count == 0:
        return list(views)
    rng = np.random.default_rng([seed, 0x717])
    out = []
    for index, base in enumerate(views):
        out.append(base)
        offsets = rng.uniform(-degrees, degrees, size=(count, 3))
        for dy, dp, dr in offsets:
            out.append(
                replace(
                    base,
                    yaw=float(np.clip(round(base.yaw + dy, 3), -90, 90)),
                    pitch=float(np.clip(round(base.pitch + dp, 3), -90, 90)),
                    roll=round(base.roll + dr, 3),
                    kind="jitter",
                    group=index,
                )
            )
    return out


def with_expressions(views: Sequence[View], expressions: Sequence[Expression]) -> list[View]:
    """Every view under every expression (views outer, expressions inner); a view that has
    an expression of its own (a controlled row's) keeps it, once."""
    return [
        replace(v, expression=e) if not v.expression.weights else v
        for v in views
        for e in (expressions if not v.expression.weights else [None])
    ]


def read_views_csv(path: str | Path) -> list[View]:
    """Controlled views from a CSV with columns yaw, pitch, roll, light_azimuth,
    light_elevation (missing pose columns are 0; a row with neither light column is lit as
    photographed, one with either the missing one 0), optional ambient and intensity, an optional
    ``expression`` (a preset or ``blendshape:weight``) and further columns named after
    blendshapes (weights)."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:  # -sig: a spreadsheet's BOM
            reader = csv.DictReader(fh)
            header = [str(name).strip() for name in reader.fieldnames or ()]
            twice = next((name for name in header if header.count(name) > 1), None)
            if twice is not None:
                raise ParameterError(f"{path}: the column {twice[:40]!r} appears twice")
            rows = list(reader)
    except OSError as exc:
        raise ParameterError(f"cannot read views file {path}: {exc.strerror}") from None
    except (csv.Error, UnicodeDecodeError) as exc:
        raise ParameterError(f"{path} is not a CSV file: {exc}") from None
    if not rows:
        raise ParameterError(f"{path} has no views (a header line and one row per view)")
    return [view_from_row(row, f"{path.name} row {i + 2}") for i, row in enumerate(rows)]


def view_from_row(row: dict, where: str = "view") -> View:
    """A controlled view from a mapping of column -> value (see :func:`read_views_csv`)."""
    row = {str(k).strip(): v for k, v in row.items() if k is not None}
    kwargs = {}
    for column in POSE_COLUMNS + LIGHT_COLUMNS + OPTIONAL_COLUMNS:
        value = row.pop(column, None)
        if value not in (None, ""):
            kwargs[column] = _number(value, f"{where}: {column}")
    expression_item = row.pop("expression", None)
    weights = {k: _number(v, f"{where}: {k}") for k, v in row.items() if v not in (None, "")}
    try:
        if expression_item and weights:
            raise ParameterError("give an expression or blendshape columns, not both")
        if weights:
            expression = Expression.parse({"name": "custom", "weights": weights})
        else:
            expression = Expression.parse(expression_item or "neutral")
        return View(**kwargs, expression=expression, kind="controlled")
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None


def view_to_row(view: View) -> dict:
    """The inverse of :func:`view_from_row` (for the saved spec)."""
    row = {c: getattr(view, c) for c in POSE_COLUMNS}
    if not view.as_photographed:
        row.update({c: getattr(view, c) for c in LIGHT_COLUMNS})
    row.update({c: getattr(view, c) for c in OPTIONAL_COLUMNS if getattr(view, c) is not None})
    if view.expression.photographed:
        row["expression"] = PHOTOGRAPHED
    elif view.expression.weights:
        row["expression"] = {"name": view.expression.name, "weights": dict(view.expression.weights)}
    return row

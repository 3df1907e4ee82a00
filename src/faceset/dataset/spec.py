"""The dataset spec: one YAML or JSON file that holds everything a ``faceset make`` run
renders (views, expressions, camera, size, background, degradations, the fit's options).

It is validated here with one-line errors that name the offending key, completed with the
defaults, and saved with the output (``OUT/spec.yaml``) in that complete form, the controlled
views included, so that a run can be reproduced exactly from its own output. Defaults follow
the dissertation: poses yaw -30..30 and pitch -10..10 (Fig 5.11), lights azimuth -60..60 and
elevation -30..30 (Fig 5.10).
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass
from pathlib import Path

import yaml

from ..errors import ParameterError
from .views import (
    Expression,
    View,
    grid_views,
    jittered,
    random_views,
    span,
    values,
    view_from_row,
    view_to_row,
    with_expressions,
)

FORMATS = ("png", "jpg")
BACKGROUNDS = ("photo", "original", "colour", "random", "folder")
EXTRA_OUTPUTS = ("mask", "depth", "normals")
PROJECTIONS = ("weak_perspective", "perspective", "orthographic")
GLASSES = ("removed", "worn")
AUTO = "auto"  # shadows, background.relit, framing: decided per view or per photo
MAX_FITS = 16

DEFAULTS: dict = {
    "size": 128,
    "format": "png",
    "jpeg_quality": 95,
    "supersample": 2,
    "framing": "auto",  # a tight crop: "photo" (its frame); else 2.0 (asset.face_frame)
    "camera": {"projection": None, "distance": None},  # None: as fitted
    "background": {
        "type": "original",  # the photo meshed on the head (dataset/meshing.py)
        "colour": [0.5, 0.5, 0.5],
        "folder": None,
        "relit": "auto",  # true: the photo's frame relit by each view's light; auto: by a
        # view's given light (not one lit as photographed)
    },
    "glasses": "worn",  # the photo's glasses on the head as it shows them (worn_glasses.py)
    "poses": {
        "yaw": {"min": -30, "max": 30, "step": 10},
        "pitch": {"min": -10, "max": 10, "step": 10},
        "roll": 0,
        "relative": False,  # true: yaw, pitch and roll are offsets from the fitted pose
    },
    "lights": {
        "azimuth": {"min": -60, "max": 60, "step": 30},
        "elevation": {"min": -30, "max": 30, "step": 30},
        "shadows": "auto",  # cast shadows (render/shadow.py); auto: under a given light
        "ambient_share": None,  # None: the fitted split of ambient and directional light
        "specular": 0.0,  # K_s of the views (eq 3.7); "fitted": the fit's K_s (chunk.view_scene)
        "relative": False,  # true: azimuth and elevation are offsets from the fitted light
    },
    "random": {
        "count": 0,
        "yaw": [-30, 30],
        "pitch": [-10, 10],
        "roll": [0, 0],
        "azimuth": [-60, 60],
        "elevation": [-30, 30],
    },
    "views": None,  # controlled views (rows): replace the grid and the random views
    "jitter": {"count": 0, "degrees": 3.0},
    "expressions": ["neutral"],
    "degrade": {"blur": 0, "noise": 0, "jpeg": None, "downscale": 1},
    "outputs": [],
    "seed": 0,
    "model": None,  # None: the model store's default
    "fit": {"optimizer": "de+lm", "texture": "projection", "texture_size": 512},
    "fits": 3,  # n fits of the photo (seeds fit.seed + 0 .. n - 1), view i from fit i mod n
}


def read_spec_file(path: str | Path) -> dict | None:
    """The mapping a YAML or JSON spec file holds, as written (not yet validated)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ParameterError(f"cannot read spec {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"spec {path} is not a text file") from None
    try:
        return json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        first = str(exc).splitlines()[0]
        raise ParameterError(f"spec {path} does not parse: {first}") from None


def _check_keys(data, defaults: dict, where: str) -> dict:
    if not isinstance(data, dict):
        raise ParameterError(f"spec: {where or 'the spec'} must be a mapping")
    unknown = sorted(set(data) - set(defaults))
    if unknown:
        raise ParameterError(
            f"spec: unknown key {(where + '.' if where else '') + unknown[0]!r}"
            f" (expected one of {', '.join(defaults)})"
        )
    return data


def _merge(data: dict, defaults: dict, where: str = "") -> dict:
    """Defaults completed by ``data``, recursively for the mapping-valued keys."""
    _check_keys(data, defaults, where)
    out = copy.deepcopy(defaults)
    for key, value in data.items():
        default = defaults[key]
        if isinstance(default, dict) and key != "fit" and not _is_range(default):
            out[key] = _merge(value, default, f"{where}.{key}" if where else key)
        else:
            out[key] = value
    return out


def _is_range(value) -> bool:
    return isinstance(value, dict) and {"min", "max"} <= set(value)


def _int(value, what: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
        raise ParameterError(f"spec: {what} must be a whole number, got {value!r}")
    if not lo <= value <= hi:
        raise ParameterError(f"spec: {what} must be in [{lo}, {hi}], got {value}")
    return int(value)


def _number_or(value, what: str, lo: float, hi: float, keyword: str | None) -> None:
    """Refuse ``value`` unless it is a number in [lo, hi] or ``keyword`` (None: null)."""
    if (value is None) if keyword is None else (value == keyword):
        return
    if isinstance(value, bool) or not isinstance(value, int | float) or not lo <= value <= hi:
        other = "null" if keyword is None else repr(keyword)
        raise ParameterError(
            f"spec: {what} must be a number in [{lo:g}, {hi:g}] or {other}, got {value!r}"
        )


def _choice(value, what: str, choices) -> str:
    if value not in choices:
        raise ParameterError(f"spec: {what} must be one of {', '.join(choices)}, got {value!r}")
    return value


@dataclass(frozen=True)
class Degradation:
    """Per-image degradations, each a fixed value or a [low, high] range drawn per image:
    Gaussian blur sigma (pixels), Gaussian noise sigma (of [0, 1] intensities), JPEG quality
    (None: none) and a down-scaling factor (shrunk by it, then back to the output size)."""

    blur: tuple[float, float] = (0.0, 0.0)
    noise: tuple[float, float] = (0.0, 0.0)
    jpeg: tuple[float, float] | None = None
    downscale: tuple[float, float] = (1.0, 1.0)

    @classmethod
    def parse(cls, data: dict) -> Degradation:
        blur, noise = span(data["blur"], "degrade.blur"), span(data["noise"], "degrade.noise")
        jpeg = None if data["jpeg"] is None else span(data["jpeg"], "degrade.jpeg")
        downscale = span(data["downscale"], "degrade.downscale")
        if min(blur) < 0 or min(noise) < 0:
            raise ParameterError("spec: degrade.blur and degrade.noise must be >= 0")
        if jpeg is not None and not (jpeg[0] >= 1 and jpeg[1] <= 100):
            raise ParameterError("spec: degrade.jpeg (quality) must be within [1, 100]")
        if downscale[0] < 1:
            raise ParameterError("spec: degrade.downscale must be >= 1")
        return cls(blur, noise, jpeg, downscale)

    @property
    def active(self) -> bool:
        return (
            max(self.blur) > 0
            or max(self.noise) > 0
            or self.jpeg is not None
            or max(self.downscale) > 1
        )


@dataclass(frozen=True)
class DatasetSpec:
    """A validated, complete spec (``data`` is the complete mapping that is saved)."""

    data: dict

    @classmethod
    def parse(cls, data: dict | None = None) -> DatasetSpec:
        """Validate ``data`` (a partial spec) and complete it with the defaults."""
        merged = _merge(data or {}, DEFAULTS)
        spec = cls(merged)
        spec.views()  # every view-making key is checked here
        spec.degradation  # noqa: B018  (validates)
        _int(merged["size"], "size", 16, 4096)
        _choice(merged["format"], "format", FORMATS)
        _choice(merged["glasses"], "glasses", GLASSES)
        _int(merged["jpeg_quality"], "jpeg_quality", 1, 100)
        _int(merged["supersample"], "supersample", 1, 4)
        _int(merged["seed"], "seed", 0, 2**32 - 1)
        _int(merged["fits"], "fits", 1, MAX_FITS)
        if not (
            isinstance(merged["lights"]["shadows"], bool) or merged["lights"]["shadows"] == AUTO
        ):
            raise ParameterError(
                "spec: lights.shadows must be true, false or auto, got "
                f"{merged['lights']['shadows']!r}"
            )
        if not isinstance(merged["poses"]["relative"], bool):
            raise ParameterError(
                f"spec: poses.relative must be true or false, got {merged['poses']['relative']!r}"
            )
        if not isinstance(merged["lights"]["relative"], bool):
            raise ParameterError(
                f"spec: lights.relative must be true or false, got {merged['lights']['relative']!r}"
            )
        _number_or(merged["lights"]["ambient_share"], "lights.ambient_share", 0, 1, None)
        _number_or(merged["lights"]["specular"], "lights.specular", 0, 1, "fitted")
        framing = merged["framing"]
        if framing not in (AUTO, "photo") and (
            isinstance(framing, bool)
            or not isinstance(framing, int | float)
            or not 1 <= framing <= 10
        ):
            raise ParameterError(
                f"spec: framing must be a number in [1, 10], 'photo' or 'auto', got {framing!r}"
            )
        camera = merged["camera"]
        if camera["projection"] is not None:
            _choice(camera["projection"], "camera.projection", PROJECTIONS)
        distance = camera["distance"]
        if distance is not None and not (isinstance(distance, int | float) and distance > 0):
            raise ParameterError(f"spec: camera.distance must be positive cm, got {distance!r}")
        background = merged["background"]
        _choice(background["type"], "background.type", BACKGROUNDS)
        colour = background["colour"]
        if not (
            isinstance(colour, list | tuple)
            and len(colour) == 3
            and all(isinstance(c, int | float) and 0 <= c <= 1 for c in colour)
        ):
            raise ParameterError("spec: background.colour must be [r, g, b] within [0, 1]")
        if not (isinstance(background["relit"], bool) or background["relit"] == AUTO):
            raise ParameterError(
                f"spec: background.relit must be true, false or auto, got {background['relit']!r}"
            )
        if background["relit"] is True and background["type"] not in ("photo", "original"):
            raise ParameterError(
                "spec: background.relit relights the photo's frame; it needs "
                "background.type photo or original, not "
                f"{background['type']}"
            )
        if background["type"] == "folder":
            folder = background["folder"]
            if not folder or not Path(folder).is_dir():
                raise ParameterError(f"spec: background.folder {folder!r} is not a folder")
        outputs = merged["outputs"]
        if not isinstance(outputs, list):
            raise ParameterError("spec: outputs must be a list (mask, depth, normals)")
        for item in outputs:
            _choice(item, "outputs", EXTRA_OUTPUTS)
        if not isinstance(merged["fit"], dict):
            raise ParameterError("spec: fit must be a mapping of faceset fit options")
        spec.fit_options()  # validates
        return spec

    @classmethod
    def load(cls, path: str | Path) -> DatasetSpec:
        """Read a YAML or JSON spec file."""
        return cls.parse(read_spec_file(path))

    def with_views(self, views: list[View]) -> DatasetSpec:
        """The same spec with these controlled views (``--views FILE.csv``)."""
        return DatasetSpec.parse({**self.data, "views": [view_to_row(v) for v in views]})

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.data, sort_keys=False)

    @property
    def expressions(self) -> list[Expression]:
        items = self.data["expressions"]
        if not isinstance(items, list) or not items:
            raise ParameterError("spec: expressions must be a non-empty list")
        expressions = [Expression.parse(item) for item in items]
        names = [e.name for e in expressions]
        if len(set(names)) != len(names):
            raise ParameterError("spec: expressions must have distinct names")
        return expressions

    @property
    def degradation(self) -> Degradation:
        return Degradation.parse(self.data["degrade"])

    def base_views(self) -> list[View]:
        """The views before jitter and expressions: the controlled rows if any, else the
        grid followed by the random views."""
        d = self.data
        if d["views"] is not None:
            if not isinstance(d["views"], list) or not d["views"]:
                raise ParameterError("spec: views must be a non-empty list of rows")
            return [
                view_from_row(dict(row) if isinstance(row, dict) else {}, f"spec views[{i}]")
                for i, row in enumerate(d["views"])
            ]
        poses, lights, rnd = d["poses"], d["lights"], d["random"]
        views = grid_views(
            values(poses["yaw"], "poses.yaw"),
            values(poses["pitch"], "poses.pitch"),
            values(poses["roll"], "poses.roll"),
            values(lights["azimuth"], "lights.azimuth"),
            values(lights["elevation"], "lights.elevation"),
        )
        count = _int(rnd["count"], "random.count", 0, 10_000_000)
        if count:
            ranges = {
                "yaw": span(rnd["yaw"], "random.yaw"),
                "pitch": span(rnd["pitch"], "random.pitch"),
                "roll": span(rnd["roll"], "random.roll"),
                "light_azimuth": span(rnd["azimuth"], "random.azimuth"),
                "light_elevation": span(rnd["elevation"], "random.elevation"),
            }
            views += random_views(count, ranges, d["seed"])
        return views

    def views(self) -> list[View]:
        """Every view of one identity, in a fixed order (the image index is the position)."""
        jitter = self.data["jitter"]
        count = _int(jitter["count"], "jitter.count", 0, 1000)
        degrees = jitter["degrees"]
        if not isinstance(degrees, int | float) or not 0 <= degrees <= 45:
            raise ParameterError(f"spec: jitter.degrees must be in [0, 45], got {degrees!r}")
        views = jittered(self.base_views(), count, float(degrees), self.data["seed"])
        return with_expressions(views, self.expressions)

    def fit_options(self):
        """The :class:`~faceset.fitting.pipeline.FitOptions` and texture settings of the
        spec's ``fit`` mapping: (options, texture method, texture size)."""
        from ..fitting.pipeline import FitOptions

        fit = dict(self.data["fit"])
        method = _choice(fit.pop("texture", "projection"), "fit.texture", ("projection", "mls"))
        size = _int(fit.pop("texture_size", 512), "fit.texture_size", 64, 4096)
        try:
            options = FitOptions(**fit)
        except TypeError as exc:
            raise ParameterError(f"spec: fit: {exc}") from None
        return options, method, size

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
import math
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
# files: one image file each under images/<identity>/ (imagefolder, torchvision ImageFolder);
# parquet: the images inside Parquet shards under data/ (Hugging Face's own layout)
LAYOUTS = ("files", "parquet")
PROJECTIONS = ("weak_perspective", "perspective", "orthographic")
GLASSES = ("removed", "worn")
ANTIALIASING = (
    "supersample",
    "edge",
)  # chunk.render_chunk: every pixel's samples, or the outline's
AUTO = "auto"  # shadows, relit, framing, ambient_share: decided per view or per photo
MAX_FITS = 16
# Bounds on the work a spec asks for, checked before any view is made or any work starts.
MAX_SPEC_BYTES = 1_000_000  # a spec file
MAX_SPEC_NODES = 100_000  # values in a spec, YAML aliases expanded (an alias bomb is refused)
MAX_IMAGES = 200_000  # images per identity (views x jitter x expressions)
MAX_RENDER_SIDE = 4096  # size x supersample: the side of the image rendered before shrinking
MAX_TOTAL_PIXELS = 40_000_000_000  # images x size^2 of one identity
MAX_SHOWN = 40  # characters of a user's value shown in a message
# The ranges of the numeric options of the spec's fit mapping (FitOptions' fields): (low,
# high, whole number, null allowed). Every other key is handed to FitOptions, which checks it.
FIT_RANGES = {
    "diffusion": (0, 200, True, False),
    "shape_modes": (0, 1000, True, False),
    "population": (4, 1000, True, False),
    "generations": (1, 10_000, True, False),
    "f": (0.0, 2.0, False, False),
    "cr": (0.0, 1.0, False, False),
    "time_budget": (0.001, 86_400.0, False, True),
    "contour_iterations": (0, 200, True, False),
    "focal": (0.001, 1e6, False, True),
    "work_size": (32, 512, True, False),
    "seed": (0, 2**32 - 1, True, False),
    "face_index": (0, 1000, True, True),
    "ambient_share": (0.0, 1.0, False, True),
}
FIT_STRINGS = ("detector", "landmarker", "optimizer", "projection", "strategy", "texture")
DEGRADE_RANGES = {"blur": (0.0, 64.0), "noise": (0.0, 1.0), "downscale": (1.0, 64.0)}

DEFAULTS: dict = {
    "size": 128,
    "format": "png",
    "jpeg_quality": 95,
    "supersample": 2,
    "antialiasing": "supersample",  # edge: supersample's samples at the outline only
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
        "ambient_share": "auto",  # None: the fitted split of ambient and directional light;
        # auto: one lamp's under a given light (chunk.LAMP_AMBIENT_SHARE), else the fitted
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
    "layout": "files",
    "seed": 0,
    "model": None,  # None: the model store's default
    "fit": {"optimizer": "de+lm", "texture": "projection", "texture_size": 512},
    "fits": 3,  # n fits of the photo (seeds fit.seed + 0 .. n - 1), view i from fit i mod n
}


def show(value) -> str:
    """A user's value for a message: its repr, cut to ``MAX_SHOWN`` characters (a huge
    value is never echoed, nor walked: containers are shown by their type and length)."""
    if isinstance(value, dict | list | tuple):
        return f"a {type(value).__name__} of {len(value)} items"
    if isinstance(value, str) and len(value) > MAX_SHOWN:
        return repr(value[:MAX_SHOWN]) + f"... ({len(value)} characters)"
    text = repr(value)
    return text if len(text) <= MAX_SHOWN else text[:MAX_SHOWN] + "..."


class _SpecLoader(yaml.SafeLoader):
    """YAML's safe loader refusing duplicate keys (which would silently take the last)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:
                raise ParameterError("spec: a key that is not a plain value") from None
            if duplicate:
                line = key_node.start_mark.line + 1
                raise ParameterError(f"spec: duplicate key {show(key)} (line {line})")
            seen.add(key)
        return super().construct_mapping(node, deep)


def _no_duplicate_keys(pairs):
    out = {}
    for key, value in pairs:
        if key in out:
            raise ParameterError(f"spec: duplicate key {show(key)}")
        out[key] = value
    return out


def count_nodes(data, limit: int = MAX_SPEC_NODES) -> int:
    """The values in ``data`` counted as if every shared reference (a YAML alias) were
    written out, stopping past ``limit``: an alias bomb is a few hundred bytes that expand
    to billions of values, and walking it whole is the attack."""
    count, stack = 0, [data]
    while stack:
        item = stack.pop()
        count += 1
        if count > limit:
            return count
        if isinstance(item, dict):
            stack.extend(item.keys())
            stack.extend(item.values())
        elif isinstance(item, list | tuple):
            stack.extend(item)
    return count


def parse_spec_text(text: str, suffix: str = ".yaml"):
    """What a YAML (or, for ``suffix`` .json, JSON) spec text holds, not yet validated:
    bounded in size and in expanded values, duplicate keys refused."""
    if len(text) > MAX_SPEC_BYTES:
        raise ParameterError(f"spec: the file is larger than {MAX_SPEC_BYTES // 1000} kB")
    text = text.removeprefix("\ufeff")  # a byte-order mark, as some editors save
    try:
        if suffix.lower() == ".json":
            data = json.loads(text, object_pairs_hook=_no_duplicate_keys)
        else:
            data = yaml.load(text, Loader=_SpecLoader)  # noqa: S506  (a safe loader)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ParameterError(f"spec does not parse: {first[:200]}") from None
    except RecursionError:
        raise ParameterError("spec: nested too deeply") from None
    if count_nodes(data) > MAX_SPEC_NODES:
        raise ParameterError(
            f"spec: more than {MAX_SPEC_NODES} values once its YAML aliases are expanded"
        )
    return data


def read_spec_file(path: str | Path) -> dict | None:
    """The mapping a YAML or JSON spec file holds, as written (not yet validated)."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_SPEC_BYTES:
            raise ParameterError(f"spec {path}: larger than {MAX_SPEC_BYTES // 1000} kB")
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise ParameterError(f"cannot read spec {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"spec {path} is not a text file") from None
    try:
        return parse_spec_text(text, path.suffix)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None


def _check_keys(data, defaults: dict, where: str) -> dict:
    if not isinstance(data, dict):
        raise ParameterError(f"spec: {where or 'the spec'} must be a mapping")
    unknown = sorted((k for k in data if k not in defaults), key=str)
    if unknown:
        raise ParameterError(
            f"spec: unknown key {show((where + '.' if where else '') + str(unknown[0]))}"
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


def _is_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)


def _int(value, what: str, lo: int, hi: int) -> int:
    if not _is_number(value) or value != int(value):
        raise ParameterError(f"spec: {what} must be a whole number, got {show(value)}")
    if not lo <= value <= hi:
        raise ParameterError(f"spec: {what} must be in [{lo}, {hi}], got {show(value)}")
    return int(value)


def _number_or(value, what: str, lo: float, hi: float, *keywords: str | None) -> None:
    """Refuse ``value`` unless it is a number in [lo, hi] or one of ``keywords`` (None: null)."""
    if any(
        (value is None) if k is None else (isinstance(value, str) and value == k) for k in keywords
    ):
        return
    if not _is_number(value) or not lo <= value <= hi:
        other = " or ".join("null" if k is None else repr(k) for k in keywords)
        raise ParameterError(
            f"spec: {what} must be a number in [{lo:g}, {hi:g}] or {other}, got {show(value)}"
        )


def _choice(value, what: str, choices) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(f"spec: {what} must be one of {', '.join(choices)}, got {show(value)}")
    return value


def _range(item, what: str, lo: float, hi: float) -> None:
    """Refuse a fixed value or a [low, high] range (a degradation, a random range) that
    leaves [lo, hi]."""
    parts = (
        [item.get("min"), item.get("max")]
        if isinstance(item, dict)
        else (item if isinstance(item, list | tuple) else [item])
    )
    for part in parts:
        if not _is_number(part):
            raise ParameterError(f"spec: {what} must be finite numbers, got {show(part)}")
        if not lo <= part <= hi:
            raise ParameterError(f"spec: {what} must lie within [{lo:g}, {hi:g}], got {part:g}")


def _count_values(item, what: str) -> int:
    """How many grid values ``item`` (see views.values) gives, without making them."""
    if isinstance(item, dict):
        lo, hi = item.get("min"), item.get("max")
        step = item.get("step", 1.0 if lo == hi else None)
        if step is None and _is_number(lo) and _is_number(hi):
            step = hi - lo
        for name, value in (("min", lo), ("max", hi), ("step", step)):
            if not _is_number(value):
                raise ParameterError(f"spec: {what} {name} must be a finite number")
        _range([lo, hi], what, -360.0, 360.0)
        if step <= 0 or hi < lo:
            return 1  # views.values says what is wrong
        return int(math.floor((hi - lo) / step + 1e-9)) + 1
    if isinstance(item, list | tuple):
        return max(1, len(item))
    return 1


def _check_work(merged: dict) -> None:
    """The images, pixels and memory a spec asks for, within bounds (before any view is
    made): one line naming the keys and the limit."""
    poses, lights, rnd, jitter = (
        merged["poses"],
        merged["lights"],
        merged["random"],
        merged["jitter"],
    )
    expressions = merged["expressions"]
    n_expressions = len(expressions) if isinstance(expressions, list) else 1
    n_jitter = 1 + _int(jitter["count"], "jitter.count", 0, 1000)
    views = merged["views"]
    if views is not None:
        if not isinstance(views, list) or not views:
            raise ParameterError("spec: views must be a non-empty list of rows")
        for i, row in enumerate(views):
            if not isinstance(row, dict):
                raise ParameterError(
                    f"spec: views[{i}] must be a mapping of column: value, got {show(row)}"
                )
        base, keys = len(views), "views"
    else:
        grid = 1
        for key, item in (
            ("poses.yaw", poses["yaw"]),
            ("poses.pitch", poses["pitch"]),
            ("poses.roll", poses["roll"]),
            ("lights.azimuth", lights["azimuth"]),
            ("lights.elevation", lights["elevation"]),
        ):
            grid *= _count_values(item, key)
            if grid > MAX_IMAGES:
                raise ParameterError(
                    f"spec: the pose and light grid (up to {key}) has more than {MAX_IMAGES} "
                    "views; use larger steps"
                )
        count = _int(rnd["count"], "random.count", 0, MAX_IMAGES)
        for key in ("yaw", "pitch", "roll", "azimuth", "elevation"):
            if rnd[key] is None and key in ("azimuth", "elevation"):
                continue  # a light's null: lit as photographed (views.span)
            _range(rnd[key], f"random.{key}", -360.0, 360.0)
        base, keys = grid + count, "the grid and random.count"
    images = base * n_jitter * n_expressions
    if images > MAX_IMAGES:
        raise ParameterError(
            f"spec: {keys} x jitter.count x expressions make {images} images per identity, "
            f"more than the {MAX_IMAGES} limit"
        )
    size = _int(merged["size"], "size", 16, MAX_RENDER_SIDE)
    supersample = _int(merged["supersample"], "supersample", 1, 4)
    if size * supersample > MAX_RENDER_SIDE:
        raise ParameterError(
            f"spec: size x supersample is {size * supersample} pixels a side, more than the "
            f"{MAX_RENDER_SIDE} limit (lower supersample)"
        )
    if images * size * size > MAX_TOTAL_PIXELS:
        raise ParameterError(
            f"spec: {images} images of size {size} are more than {MAX_TOTAL_PIXELS:.0e} "
            "pixels per identity"
        )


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
        for key, (lo, hi) in DEGRADE_RANGES.items():
            _range(data[key], f"degrade.{key}", lo, hi)
        if data["jpeg"] is not None:
            _range(data["jpeg"], "degrade.jpeg", 1, 100)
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
        if data is not None and count_nodes(data) > MAX_SPEC_NODES:
            raise ParameterError(f"spec: more than {MAX_SPEC_NODES} values")
        merged = _merge(data or {}, DEFAULTS)
        spec = cls(merged)
        _check_work(merged)  # the amount of work first, before any view is made
        spec.views()  # every view-making key is checked here
        spec.degradation  # noqa: B018  (validates)
        _int(merged["size"], "size", 16, 4096)
        _choice(merged["format"], "format", FORMATS)
        _choice(merged["glasses"], "glasses", GLASSES)
        _choice(merged["layout"], "layout", LAYOUTS)
        _int(merged["jpeg_quality"], "jpeg_quality", 1, 100)
        _int(merged["supersample"], "supersample", 1, 4)
        _choice(merged["antialiasing"], "antialiasing", ANTIALIASING)
        if merged["antialiasing"] == "edge" and merged["supersample"] == 1:
            raise ParameterError(
                "spec: antialiasing edge samples the outline supersample x supersample times: "
                "it needs supersample 2 or more"
            )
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
        _number_or(merged["lights"]["ambient_share"], "lights.ambient_share", 0, 1, AUTO, None)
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
        _number_or(distance, "camera.distance (cm)", 1, 100_000, None)
        background = merged["background"]
        _choice(background["type"], "background.type", BACKGROUNDS)
        colour = background["colour"]
        if not (
            isinstance(colour, list | tuple)
            and len(colour) == 3
            and all(_is_number(c) and 0 <= c <= 1 for c in colour)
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
            if not isinstance(folder, str) or not folder or not Path(folder).is_dir():
                raise ParameterError(f"spec: background.folder {show(folder)} is not a folder")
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
            for i, row in enumerate(d["views"]):
                if not isinstance(row, dict):
                    raise ParameterError(f"spec: views[{i}] must be a mapping, got {show(row)}")
            return [
                view_from_row(dict(row), f"spec views[{i}]") for i, row in enumerate(d["views"])
            ]
        poses, lights, rnd = d["poses"], d["lights"], d["random"]
        views = grid_views(
            values(poses["yaw"], "poses.yaw"),
            values(poses["pitch"], "poses.pitch"),
            values(poses["roll"], "poses.roll"),
            values(lights["azimuth"], "lights.azimuth"),
            values(lights["elevation"], "lights.elevation"),
        )
        count = _int(rnd["count"], "random.count", 0, MAX_IMAGES)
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
        if not _is_number(degrees) or not 0 <= degrees <= 45:
            raise ParameterError(f"spec: jitter.degrees must be in [0, 45], got {show(degrees)}")
        views = jittered(self.base_views(), count, float(degrees), self.data["seed"])
        return with_expressions(views, self.expressions)

    def fit_options(self):
        """The :class:`~faceset.fitting.pipeline.FitOptions` and texture settings of the
        spec's ``fit`` mapping: (options, texture method, texture size)."""
        from ..fitting.pipeline import FitOptions

        fit = dict(self.data["fit"])
        _check_fit_values(fit)
        method = _choice(fit.pop("texture", "projection"), "fit.texture", ("projection", "mls"))
        size = _int(fit.pop("texture_size", 512), "fit.texture_size", 64, 4096)
        try:
            options = FitOptions(**fit)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"spec: fit: {str(exc)[:200]}") from None
        return options, method, size


def _check_fit_values(fit: dict) -> None:
    """The spec's fit mapping: every numeric option within ``FIT_RANGES``, every named one a
    short string, before FitOptions sees them."""
    for key, value in fit.items():
        if not isinstance(key, str):
            raise ParameterError(f"spec: fit: an option name must be text, got {show(key)}")
        if key in FIT_RANGES:
            lo, hi, whole, nullable = FIT_RANGES[key]
            if value is None and nullable:
                continue
            if whole:
                _int(value, f"fit.{key}", lo, hi)
            elif not _is_number(value) or not lo <= value <= hi:
                raise ParameterError(
                    f"spec: fit.{key} must be a number in [{lo:g}, {hi:g}], got {show(value)}"
                )
        elif key in FIT_STRINGS and not (isinstance(value, str) and len(value) <= MAX_SHOWN):
            raise ParameterError(f"spec: fit.{key} must be a name, got {show(value)}")

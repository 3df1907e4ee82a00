"""The scene: every parameter that turns a morphable-model face into an image.

One immutable object holds the whole scene (after scalismo-faces): pose, camera, lighting,
model coefficients and the colour transform. Fitting proposes scenes and evaluates them;
``scene.replace(pose=...)`` gives a changed copy. Angles are degrees here, as at every
interface (DESIGN.md):

- yaw > 0 turns the face toward the image's left (the subject's right);
- pitch > 0 looks up; roll > 0 tilts the head counter-clockwise in the image;
- light azimuth > 0 puts the light on the subject's right (the image's left), elevation > 0
  above the horizon, and (0, 0) is the camera direction.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .errors import ParameterError

Projection = Literal["orthographic", "weak_perspective", "perspective"]
PROJECTIONS: tuple[str, ...] = ("orthographic", "weak_perspective", "perspective")


class _Replaceable:
    def replace(self, **changes):
        """A copy with the named fields changed (the object itself never changes)."""
        return dataclasses.replace(self, **changes)


def _rgb(value, name: str) -> tuple[float, float, float]:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,))
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class Pose(_Replaceable):
    """Rigid head pose plus per-axis scale (sec 5.1.2), in model centimetres.

    The model vertex X becomes ``R(yaw, pitch, roll) @ (scale * X) + translation``.
    """

    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self):
        for name in ("yaw", "pitch", "roll"):
            if not np.isfinite(getattr(self, name)):
                raise ParameterError(f"pose {name} must be finite")
        object.__setattr__(self, "translation", _rgb(self.translation, "pose translation"))
        object.__setattr__(self, "scale", _rgb(self.scale, "pose scale"))
        if min(self.scale) <= 0:
            raise ParameterError(f"pose scale must be positive, got {self.scale}")


@dataclass(frozen=True)
class Camera(_Replaceable):
    """A pinhole camera at (0, 0, distance) looking down -z, with square pixels.

    ``focal`` is in pixels; the principal point defaults to the image centre
    ((width - 1) / 2, (height - 1) / 2), pixel centres being at integer coordinates.
    ``projection`` selects eq 3.8 (orthographic, scaled by focal / distance), eq 3.10
    (weak perspective, focal / Z_avg) or eq 3.9 (perspective).
    """

    width: int = 256
    height: int = 256
    focal: float = 1000.0
    distance: float = 100.0
    projection: Projection = "weak_perspective"
    principal_point: tuple[float, float] | None = None

    def __post_init__(self):
        if self.projection not in PROJECTIONS:
            raise ParameterError(
                f"projection must be one of {', '.join(PROJECTIONS)}, got {self.projection!r}"
            )
        if int(self.width) < 1 or int(self.height) < 1:
            raise ParameterError(f"image size must be positive, got {self.width}x{self.height}")
        if not (self.focal > 0 and np.isfinite(self.focal)):
            raise ParameterError(f"focal length must be positive, got {self.focal}")
        if not (self.distance > 0 and np.isfinite(self.distance)):
            raise ParameterError(f"camera distance must be positive, got {self.distance}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @property
    def center(self) -> tuple[float, float]:
        """The principal point (cx, cy) in pixels."""
        if self.principal_point is not None:
            return (float(self.principal_point[0]), float(self.principal_point[1]))
        return ((self.width - 1) / 2.0, (self.height - 1) / 2.0)

    def scaled(self, factor: int) -> Camera:
        """The same view on a grid ``factor`` times finer (for supersampling)."""
        cx, cy = self.center
        return self.replace(
            width=self.width * factor,
            height=self.height * factor,
            focal=self.focal * factor,
            principal_point=((cx + 0.5) * factor - 0.5, (cy + 0.5) * factor - 0.5),
        )


@dataclass(frozen=True)
class DirectionalLight(_Replaceable):
    """A distant light from (azimuth, elevation) degrees with an RGB intensity I_dir."""

    azimuth: float = 0.0
    elevation: float = 0.0
    intensity: tuple[float, float, float] = (0.7, 0.7, 0.7)

    def __post_init__(self):
        if not (np.isfinite(self.azimuth) and np.isfinite(self.elevation)):
            raise ParameterError("light azimuth and elevation must be finite")
        if not -90.0 <= self.elevation <= 90.0:
            raise ParameterError(f"light elevation must be in [-90, 90], got {self.elevation}")
        object.__setattr__(self, "intensity", _rgb(self.intensity, "light intensity"))


@dataclass(frozen=True)
class Lighting(_Replaceable):
    """Phong illumination (eq 3.7): ambient I_a, directional lights, specular K_s and n.

    ``spherical_harmonics`` optionally replaces ambient + diffuse by a 9-coefficient
    irradiance per channel (shape (9, 3), Ramamoorthi & Hanrahan 2001); specular terms of the
    directional lights still apply. ``shadows``: the directional lights cast shadows
    (render/shadow.py), beyond eq 3.7.
    """

    ambient: tuple[float, float, float] = (0.35, 0.35, 0.35)
    lights: tuple[DirectionalLight, ...] = (DirectionalLight(),)
    specular: float = 0.05
    shininess: float = 20.0
    spherical_harmonics: tuple[tuple[float, float, float], ...] | None = None
    shadows: bool = False

    def __post_init__(self):
        object.__setattr__(self, "ambient", _rgb(self.ambient, "ambient light"))
        object.__setattr__(self, "lights", tuple(self.lights))
        if self.specular < 0:
            raise ParameterError(f"specular reflectance must be >= 0, got {self.specular}")
        if self.shininess <= 0:
            raise ParameterError(f"shininess must be positive, got {self.shininess}")
        if self.spherical_harmonics is not None:
            sh = np.asarray(self.spherical_harmonics, dtype=float)
            if sh.shape != (9, 3):
                raise ParameterError(f"spherical harmonics need shape (9, 3), got {sh.shape}")
            object.__setattr__(self, "spherical_harmonics", tuple(map(tuple, sh.tolist())))


@dataclass(frozen=True)
class ColourTransform(_Replaceable):
    """The six HSI offset / amplifier parameters of sec 5.1.3 (hue in degrees, saturation
    and intensity in [0, 1] units): X' = (X + offset) * gain for X in H, S, I."""

    hue_offset: float = 0.0
    hue_gain: float = 1.0
    saturation_offset: float = 0.0
    saturation_gain: float = 1.0
    intensity_offset: float = 0.0
    intensity_gain: float = 1.0

    def __post_init__(self):
        values = dataclasses.astuple(self)
        if not all(np.isfinite(values)):
            raise ParameterError("colour transform parameters must be finite")
        if min(self.hue_gain, self.saturation_gain, self.intensity_gain) <= 0:
            raise ParameterError("colour transform gains must be positive")

    @property
    def is_identity(self) -> bool:
        return self == ColourTransform()

    def as_vector(self) -> np.ndarray:
        return np.array(dataclasses.astuple(self), dtype=float)

    @classmethod
    def from_vector(cls, v) -> ColourTransform:
        return cls(*(float(x) for x in v))


@dataclass(frozen=True)
class Coefficients(_Replaceable):
    """Model coefficients: shape alpha and colour beta (~N(0, 1), eq 3.4-3.5) and the
    expression weights. Shorter vectors than the model's bases mean "the first modes"."""

    shape: tuple[float, ...] = ()
    expression: tuple[float, ...] = ()
    colour: tuple[float, ...] = ()

    def __post_init__(self):
        for name in ("shape", "expression", "colour"):
            values = tuple(float(v) for v in np.ravel(getattr(self, name)))
            if not all(np.isfinite(values)):
                raise ParameterError(f"{name} coefficients must be finite")
            object.__setattr__(self, name, values)


@dataclass(frozen=True)
class Scene(_Replaceable):
    """Everything needed to render one image of a model face."""

    pose: Pose = field(default_factory=Pose)
    camera: Camera = field(default_factory=Camera)
    lighting: Lighting = field(default_factory=Lighting)
    coefficients: Coefficients = field(default_factory=Coefficients)
    colour_transform: ColourTransform = field(default_factory=ColourTransform)


def scene_to_dict(scene: Scene) -> dict:
    """A JSON-ready description of a scene (angles in degrees, lengths in cm)."""
    return {
        "pose": dataclasses.asdict(scene.pose),
        "camera": dataclasses.asdict(scene.camera),
        "lighting": {
            "ambient": list(scene.lighting.ambient),
            "lights": [dataclasses.asdict(light) for light in scene.lighting.lights],
            "specular": scene.lighting.specular,
            "shininess": scene.lighting.shininess,
            "spherical_harmonics": scene.lighting.spherical_harmonics,
            "shadows": scene.lighting.shadows,
        },
        "coefficients": dataclasses.asdict(scene.coefficients),
        "colour_transform": dataclasses.asdict(scene.colour_transform),
    }


def scene_from_dict(data: dict) -> Scene:
    """The inverse of :func:`scene_to_dict`."""
    lighting = data["lighting"]
    return Scene(
        pose=Pose(**data["pose"]),
        camera=Camera(**data["camera"]),
        lighting=Lighting(
            ambient=lighting["ambient"],
            lights=tuple(DirectionalLight(**light) for light in lighting["lights"]),
            specular=lighting["specular"],
            shininess=lighting["shininess"],
            spherical_harmonics=lighting.get("spherical_harmonics"),
            shadows=bool(lighting.get("shadows", False)),
        ),
        coefficients=Coefficients(**data["coefficients"]),
        colour_transform=ColourTransform(**data.get("colour_transform", {})),
    )

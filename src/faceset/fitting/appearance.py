"""The photometric cost E_I (eq 5.1, second) and the appearance stages of the fit.

    E_I = sum_{x, y in mask} rho( |I_input(x, y) - I_model(x, y)|^2 )

over a face mask (image/face_mask.py) at a working resolution (the face crop resized to
``WORK_SIZE`` pixels), with the Geman-McClure loss rho(e) = e / (e + c^2): bounded, so hair,
glasses and shadows the model cannot explain do not pull the fit (DESIGN.md, "Only skin
drives the photometric cost"). Mask pixels the model does not cover count as the loss's
maximum, 1. The mask is the landmark hull extended up over the forehead, minus the eyes, brows
and mouth interior.

For stages that keep the geometry fixed (colour, light) the face is rasterised once and each
candidate is shaded from that G-buffer (per-pixel vertex weights and normals); the shape stage
renders every candidate in one batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..geometry.normals import vertex_normals
from ..image.face_mask import face_mask
from ..image.hsi import apply_colour_transform, hsi_to_rgb, rgb_to_hsi, transform_hsi
from ..image.preprocess import DEFAULT_ITERATIONS, anisotropic_diffusion
from ..model.morphable import MorphableModel
from ..render import make_renderer, shading_terms
from ..scene import Camera, ColourTransform, DirectionalLight, Lighting, Scene

WORK_SIZE = 96
CROP_MARGIN = 1.6  # crop side over the face box side
ROBUST_SCALE = 0.1  # c of the Geman-McClure loss, in [0, 1] intensity units


@dataclass(frozen=True)
class WorkingView:
    """The photo's face crop at working resolution, with its camera, landmarks and mask."""

    image: np.ndarray  # (S, S, 3) float32 in [0, 1]
    camera: Camera
    landmarks: np.ndarray  # (68, 2) working pixels
    mask: np.ndarray  # (S, S) bool


def working_view(
    photo: np.ndarray,
    camera: Camera,
    landmarks: np.ndarray,
    box,
    size: int = WORK_SIZE,
    diffusion: int = DEFAULT_ITERATIONS,
) -> WorkingView:
    """The face crop (CROP_MARGIN times the box) of an RGB uint8 photo, resized to ``size``
    and diffused there (sec 5.1.4: the noise that matters is the noise at the scale the cost
    sees); the camera and landmarks follow: x_work = (x - x0 + 1/2) r - 1/2, f_work = f r."""
    side = CROP_MARGIN * max(box.width, box.height)
    x0 = box.x + box.width / 2 - side / 2
    y0 = box.y + box.height / 2 - side / 2
    r = size / side
    affine = np.array([[r, 0, (0.5 - x0) * r - 0.5], [0, r, (0.5 - y0) * r - 0.5]])
    work = cv2.warpAffine(
        photo, affine, (size, size), flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE
    )
    work = anisotropic_diffusion(work, diffusion)
    cx, cy = camera.center
    work_camera = camera.replace(
        width=size,
        height=size,
        focal=camera.focal * r,
        principal_point=((cx - x0 + 0.5) * r - 0.5, (cy - y0 + 0.5) * r - 0.5),
    )
    lm = (landmarks - np.array([x0, y0]) + 0.5) * r - 0.5
    return WorkingView(
        work.astype(np.float32) / 255.0, work_camera, lm, face_mask(lm, (size, size))
    )


def geman_mcclure(shaded: np.ndarray, target: np.ndarray) -> np.ndarray:
    """rho(e) = e / (e + c^2) of the mean squared RGB difference, per pixel (last axis RGB)."""
    e = np.sum((shaded - target) ** 2, axis=-1) / 3.0
    return e / (e + ROBUST_SCALE**2)


def robust_error(images: np.ndarray, coverage: np.ndarray, target: np.ndarray, mask: np.ndarray):
    """Mean Geman-McClure loss over the mask (B,) for renders (B, S, S, 3); mask pixels a
    render does not cover count 1."""
    rho = geman_mcclure(images[:, mask], target[mask][None])
    rho = np.where(coverage[:, mask] > 0.5, rho, 1.0)
    return rho.mean(axis=1)


@dataclass(frozen=True)
class GBuffer:
    """A rasterised face at fixed geometry: per-pixel vertex weights, normals and the photo's
    colour on the covered mask pixels."""

    pixels: np.ndarray  # (M,) flat indices of covered mask pixels
    corners: np.ndarray  # (M, 3) vertex indices
    weights: np.ndarray  # (M, 3) barycentrics
    normals: np.ndarray  # (M, 3) unit normals
    target: np.ndarray  # (M, 3) the working photo at those pixels
    n_mask: int  # pixels in the mask (covered or not)

    def albedo(self, colours: np.ndarray) -> np.ndarray:
        """Per-vertex colours (N, 3) interpolated at the pixels (M, 3)."""
        return np.einsum("mk,mkc->mc", self.weights, colours[self.corners])

    def error(self, rho: np.ndarray) -> np.ndarray:
        """E_I from per-pixel losses (..., M): their mean over the whole mask, the uncovered
        mask pixels counting 1."""
        return (rho.sum(axis=-1) + (self.n_mask - len(self.pixels))) / self.n_mask

    def every(self, step: int) -> GBuffer:
        """Every ``step``-th covered pixel (the mask's size scaled alike): a cheaper estimate
        of the same E_I."""
        if step <= 1:
            return self
        keep = slice(None, None, step)
        covered = len(self.pixels[keep])
        n_mask = max(1, round(self.n_mask * covered / max(len(self.pixels), 1)))
        return GBuffer(
            self.pixels[keep],
            self.corners[keep],
            self.weights[keep],
            self.normals[keep],
            self.target[keep],
            n_mask,
        )


def gbuffer(model: MorphableModel, vertices: np.ndarray, scene: Scene, view_: WorkingView):
    """Rasterise once (at the working camera of ``scene``) and keep what shading needs."""
    out = make_renderer(model.triangles).render(vertices, scene)
    tri = out.raster.triangle
    pixels = np.flatnonzero((tri >= 0) & view_.mask)
    corners = model.triangles[tri.ravel()[pixels]]
    weights = out.raster.barycentric.reshape(-1, 3)[pixels]
    vn = vertex_normals(out.projected.world, model.triangles)
    n = np.einsum("mk,mkc->mc", weights, vn[corners])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
    return GBuffer(
        pixels,
        corners,
        weights,
        n.astype(np.float32),
        view_.image.reshape(-1, 3)[pixels],
        max(int(view_.mask.sum()), 1),
    )


def shaded_error(g: GBuffer, colours: np.ndarray, lighting: Lighting) -> float:
    """E_I of per-vertex albedo ``colours`` under ``lighting`` at the G-buffer's geometry."""
    diffuse, specular = shading_terms(g.normals, lighting)
    shaded = np.clip(g.albedo(colours) * diffuse + specular, 0.0, 1.0)
    return float(g.error(geman_mcclure(shaded, g.target)))


class LightCost:
    """E_I of a population of light vectors (:meth:`KnownLight.full` of them: the Phong
    parameters of :func:`lighting_from_vector`) at fixed geometry and albedo; ``residuals``
    gives the per-pixel square roots for LM."""

    def __init__(self, g: GBuffer, colours: np.ndarray, known: KnownLight | None = None):
        self.g = g
        self.albedo = g.albedo(colours)
        self.known = known or KnownLight()

    def _rho(self, v: np.ndarray) -> np.ndarray:
        lighting = lighting_from_vector(self.known.full(v))
        diffuse, specular = shading_terms(self.g.normals, lighting)
        return geman_mcclure(np.clip(self.albedo * diffuse + specular, 0.0, 1.0), self.g.target)

    def __call__(self, population: np.ndarray) -> np.ndarray:
        return np.array([self.g.error(self._rho(v)) for v in population])

    def residuals(self, v: np.ndarray) -> np.ndarray:
        return np.sqrt(self._rho(v) / self.g.n_mask)


def colour_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Box of the six HSI parameters: hue offset, gain; saturation offset, gain; intensity
    offset, gain."""
    return (
        np.array([-40.0, 0.8, -0.4, 0.4, -0.4, 0.4]),
        np.array([40.0, 1.25, 0.4, 2.5, 0.4, 2.5]),
    )


def transformed_colours(colours: np.ndarray, vector: np.ndarray) -> np.ndarray:
    return apply_colour_transform(colours, ColourTransform.from_vector(vector))


class ColourCost:
    """E_I of a population of HSI colour transforms (P, 6) at fixed geometry and light:
    the G-buffer's albedo is converted to HSI once, each candidate only transforms it."""

    def __init__(self, g: GBuffer, colours: np.ndarray, lighting: Lighting):
        self.g = g
        self.hsi = rgb_to_hsi(g.albedo(colours))
        self.diffuse, self.specular = shading_terms(g.normals, lighting)

    def __call__(self, population: np.ndarray) -> np.ndarray:
        rgb = hsi_to_rgb(transform_hsi(self.hsi[None], np.asarray(population)[:, None, :]))
        shaded = np.clip(rgb * self.diffuse + self.specular, 0.0, 1.0)
        return self.g.error(geman_mcclure(shaded, self.g.target[None]))


def lighting_from_vector(v: np.ndarray) -> Lighting:
    """Phong parameters (ambient RGB, directional RGB, azimuth, elevation, K_s, n)."""
    light = DirectionalLight(azimuth=float(v[6]), elevation=float(v[7]), intensity=tuple(v[3:6]))
    return Lighting(
        ambient=tuple(v[:3]), lights=(light,), specular=float(v[8]), shininess=float(v[9])
    )


def lighting_to_vector(lighting: Lighting) -> np.ndarray:
    light = lighting.lights[0] if lighting.lights else DirectionalLight(intensity=(0, 0, 0))
    return np.array(
        [
            *lighting.ambient,
            *light.intensity,
            light.azimuth,
            light.elevation,
            lighting.specular,
            lighting.shininess,
        ]
    )


def light_bounds() -> tuple[np.ndarray, np.ndarray]:
    # some ambient light always: a photo's shadows are never black, and de-lighting divides
    # by the shading
    return (
        np.array([0.05] * 3 + [0.0] * 3 + [-90.0, -80.0, 0.0, 2.0]),
        np.array([1.5] * 6 + [90.0, 80.0, 0.6, 60.0]),
    )


@dataclass(frozen=True)
class KnownLight:
    """What is known of the photo's light before the fit (a calibrated studio lamp, a
    database's label): the ``direction`` (azimuth, elevation, degrees, the labels'
    convention) of its lamp and / or the ``ambient_share`` s of its intensity, per channel
    I_a = s T and I_dir = (1 - s) T with T the brightness of a surface facing the lamp
    (eq 3.7). The light's search fits the rest, as the *free* vector: T RGB (a share known)
    or I_a and I_dir RGB, then azimuth and elevation (no direction known), K_s and n. Nothing
    known: the free vector is :func:`lighting_to_vector`'s.

    Why: from one photo the fit cannot tell ambient from directional light that comes from
    near the camera (both light every surface facing it: a frontal flash is fitted as largely
    ambient), and the albedo, the photo divided by that shading, is darker
    on the sides of the face by as much; lit from the side, those sides then render too dark
    (docs/validation.md). The known light is fitted last, at the final geometry (the pipeline's
    "known light" stage); the stages before fit the light freely, as a nuisance of the shape
    fit: with the known light held there, a model without an albedo basis took the skin's
    own brightness for shape, and recognition from the views was worse than with the known
    light fitted last or the free light alone (docs/validation.md)."""

    direction: tuple[float, float] | None = None
    ambient_share: float | None = None

    def full(self, free: np.ndarray) -> np.ndarray:
        """The Phong vector(s) (..., 10) of free vector(s) (..., k)."""
        free = np.asarray(free, float)
        if self.ambient_share is None:
            intensities, rest = free[..., :6], free[..., 6:]
        else:
            total, rest = free[..., :3], free[..., 3:]
            s = self.ambient_share
            intensities = np.concatenate([s * total, (1.0 - s) * total], axis=-1)
        if self.direction is not None:
            direction = np.broadcast_to(np.array(self.direction, float), rest.shape[:-1] + (2,))
            rest = np.concatenate([direction, rest], axis=-1)
        return np.concatenate([intensities, rest], axis=-1)

    def free(self, full: np.ndarray) -> np.ndarray:
        """The free part of a Phong vector (10,) (its intensities summed with a share)."""
        full = np.asarray(full, float)
        parts = [full[:6]] if self.ambient_share is None else [full[:3] + full[3:6]]
        parts.append(full[8:] if self.direction is not None else full[6:])
        return np.concatenate(parts)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lower, upper = light_bounds()
        if self.ambient_share is not None:  # the summed intensities; the share is known
            lower, upper = lower.copy(), upper.copy()
            upper[:3] = upper[:3] + upper[3:6]
            lower[3:6] = upper[3:6] = 0.0
        return self.free(lower), self.free(upper)


def linear_light(g: GBuffer, colours: np.ndarray, known: KnownLight | None = None) -> Lighting:
    """Closed-form start for Stage II: per channel I / A = a + n . l over the face pixels
    (Lambert with ambient, the clamp ignored), solved by least squares twice, the second time
    without the pixels that face away from the first estimate's light. What is ``known``
    replaces the estimate: a known direction's I / A = a + I_dir max(0, n . l) and a known
    share's I / A = T (s + (1 - s) max(0, n . l)) are solved by least squares again."""
    ratio = g.target / np.maximum(g.albedo(colours), 0.05)
    design = np.c_[np.ones(len(g.normals)), g.normals]
    keep = np.ones(len(design), bool)
    for _ in range(2):
        coef, *_ = np.linalg.lstsq(design[keep], ratio[keep], rcond=None)  # (4, 3)
        direction = coef[1:].mean(axis=1)
        keep = g.normals @ direction > 0.05
        if keep.sum() < 20:
            break
    strength = float(np.linalg.norm(direction))
    d = direction / max(strength, 1e-9)
    azimuth = float(np.degrees(np.arctan2(-d[0], d[2])))
    elevation = float(np.degrees(np.arcsin(np.clip(d[1], -1, 1))))
    per_channel = np.clip(coef[1:].T @ d, 0.0, 1.5)
    ambient = np.clip(coef[0], 0.0, 1.5)
    known = known or KnownLight()
    if known.direction is not None:
        azimuth, elevation = known.direction
    if known.direction is not None or known.ambient_share is not None:
        unit = DirectionalLight(azimuth, elevation, (1.0, 1.0, 1.0))
        lamp = Lighting(ambient=(0.0, 0.0, 0.0), lights=(unit,), specular=0.0)
        lit = shading_terms(g.normals, lamp)[0][:, :1].astype(np.float64)
        if known.ambient_share is None:
            coef, *_ = np.linalg.lstsq(np.c_[np.ones(len(lit)), lit], ratio, rcond=None)
            ambient, per_channel = np.clip(coef[0], 0.0, 1.5), np.clip(coef[1], 0.0, 1.5)
        else:
            s = known.ambient_share
            shade = s + (1.0 - s) * lit
            total = np.clip((shade * ratio).sum(0) / max(float((shade**2).sum()), 1e-9), 0, 3)
            ambient, per_channel = s * total, (1.0 - s) * total
    return Lighting(
        ambient=tuple(ambient),
        lights=(
            DirectionalLight(
                azimuth=float(np.clip(azimuth, -90, 90)),
                elevation=float(np.clip(elevation, -80, 80)),
                intensity=tuple(per_channel),
            ),
        ),
        specular=0.02,
        shininess=10.0,
    )


class BatchAppearance:
    """E_I of many shapes at once (the shape stage): one batched render per population."""

    def __init__(self, model: MorphableModel):
        self.renderer = make_renderer(model.triangles)

    def __call__(self, vertices, colours, scene: Scene, view_: WorkingView) -> np.ndarray:
        images, coverage = self.renderer.render_batch(
            vertices, [scene] * len(vertices), colours=colours
        )
        return robust_error(images, coverage, view_.image, view_.mask)

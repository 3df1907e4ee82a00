"""Render one chunk of views of one face asset: images (encoded), optional mask, depth and
normal maps, and one label row per image.

A chunk is the unit of work of every engine (in process, local processes, Ray) and of resume:
its result depends only on the asset, the settings and the view indices, never on the engine,
the number of workers or what ran before, so every engine writes the same files. Each image
draws its background and degradations from its own random stream, seeded by (spec seed,
identity, image index).
"""

from __future__ import annotations

import functools
import zlib
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..geometry.projection import pose_matrix
from ..geometry.projection import view as project_view
from ..geometry.rotation import rotation_matrix
from ..image.io import encode_image, to_uint8
from ..render import Renderer, downsample, make_renderer, over
from ..render.backend import pixel_normals as surface_normals
from ..render.cavity import cavity_depth
from ..render.composite import drawn_over_room, floored_opacity
from ..render.lod import LevelOfDetail, cluster
from ..render.occlusion import occlusion_order
from ..render.raster import Raster
from ..render.texture import UINT8_VALUES
from ..scene import DirectionalLight, Pose, Scene
from .asset import FaceAsset
from .background import (
    background,
    head_core,
    head_matte,
    outline_normals,
    relit,
    removed_region,
)
from .degrade import Applied, degrade, draw
from .meshing import ImageMesh, head_share
from .spec import AUTO, DatasetSpec, Degradation
from .views import View
from .worn_glasses import Layer

DEPTH_UNITS_PER_CM = 100  # depth PNGs: uint16 in 1/100 cm (0 where empty)
LOD_CELL_PIXELS = 1.5  # the coarse mesh's grid cell, in pixels of the rendering grid
# a landmark within this of the drawn surface is seen: the coarse render mesh lies closer
# than this to the full model's vertices, a face part hiding a landmark lies further
VISIBLE_TOLERANCE_CM = 0.5
# lights.ambient_share auto: the ambient share of a view under a given light (one lamp)
LAMP_AMBIENT_SHARE = 0.1
NAPE_BAND = 1.5  # cm: the nape is sought this close to the nose base's height and mid-plane
NECK_RAMP = 1.0  # cm above the chin-nape plane over which the head takes over from the neck
ROOM_LEAST = 1.0 / 512.0  # a smaller share of the room behind changes no output level


@dataclass(frozen=True)
class RenderSettings:
    """What the spec says about how to render (shared by every chunk of a run)."""

    size: int = 128
    format: str = "png"
    jpeg_quality: int = 95
    supersample: int = 2
    antialiasing: str = "supersample"  # or "edge": the supersample grid at the outline only
    projection: str | None = None
    distance: float | None = None
    background: str = "original"
    colour: tuple[float, float, float] = (0.5, 0.5, 0.5)
    background_images: tuple[str, ...] = ()
    background_relit: bool | str = False  # "auto": for views with a given light
    degradation: Degradation = field(default_factory=Degradation)
    outputs: tuple[str, ...] = ()
    seed: int = 0
    shadows: bool | str = False  # "auto": for views with a given light
    ambient_share: float | str | None = AUTO  # "auto": LAMP_AMBIENT_SHARE under a given light
    specular: float | None = 0.0  # None: the fitted K_s
    relative_light: bool = False
    relative_pose: bool = False
    glasses_worn: bool = False

    def shadows_for(self, view: View) -> bool:
        """Does ``view`` cast shadows? ``auto``: where its light is given. A view lit as
        photographed keeps the photo's own shadows in its texture: a shadow map of the fitted
        light would darken them twice."""
        return (not view.as_photographed) if self.shadows == AUTO else bool(self.shadows)

    def relit_for(self, view: View) -> bool:
        """Is the photo's frame behind ``view`` relit by its light? ``auto``: where its
        light is given; under the photo's own light the frame is as photographed."""
        if self.background_relit == AUTO:
            return self.background in ("photo", "original") and not view.as_photographed
        return bool(self.background_relit)

    def ambient_share_for(self, view: View) -> float | None:
        """The ambient share s of ``view``'s light (:func:`view_scene`; None: the fitted
        split). ``auto``: a view with a given light is lit by one lamp, s =
        ``LAMP_AMBIENT_SHARE``; a view lit as photographed keeps the fitted split, which
        gives back the photo at its own pose.

        The fitted split is not what a new lamp would leave: a photo lit from near the
        camera shows ambient and directional light alike (n . l is near 1 over most of the
        face, and the texture takes the photo's shading into its albedo), so the fit's split
        of a frontal photo is its optimiser's, not the room's; turned to the side, that
        light keeps half its strength on the far cheek. The lamp's share is a setting of
        the product, chosen on half of the development subjects (docs/validation.md)."""
        if self.ambient_share == AUTO:
            return None if view.as_photographed else LAMP_AMBIENT_SHARE
        return self.ambient_share

    def scene(self, asset: FaceAsset, view: View, camera) -> Scene:
        """The scene ``view`` of ``asset`` is rendered with at ``camera`` under these
        settings (:func:`view_scene` with their shadows, light and pose rules): a view
        without a light lit as photographed, by the fitted light. ``faceset make`` and the
        web page's preview both render this scene."""
        return view_scene(
            asset,
            view,
            camera,
            self.shadows_for(view),
            self.ambient_share_for(view),
            self.relative_light,
            self.relative_pose,
            self.specular,
        )

    @property
    def random(self) -> bool:
        """Does an image draw from its random stream (random or folder backgrounds,
        degradations)? Seeding a stream costs more than compositing an image."""
        return self.background in ("random", "folder") or self.degradation.active

    @classmethod
    def of(cls, spec: DatasetSpec, background_images: tuple[str, ...] = ()) -> RenderSettings:
        d = spec.data
        return cls(
            size=d["size"],
            format=d["format"],
            jpeg_quality=d["jpeg_quality"],
            supersample=d["supersample"],
            antialiasing=d["antialiasing"],
            projection=d["camera"]["projection"],
            distance=d["camera"]["distance"],
            background=d["background"]["type"],
            colour=tuple(d["background"]["colour"]),
            background_images=background_images,
            background_relit=d["background"]["relit"],
            degradation=spec.degradation,
            outputs=tuple(d["outputs"]),
            seed=d["seed"],
            shadows=d["lights"]["shadows"],
            ambient_share=d["lights"]["ambient_share"],
            specular=None if d["lights"]["specular"] == "fitted" else d["lights"]["specular"],
            relative_light=d["lights"]["relative"],
            relative_pose=d["poses"]["relative"],
            glasses_worn=d["glasses"] == "worn",
        )


@dataclass
class ChunkResult:
    """Encoded files (relative path -> bytes) and label rows of one chunk."""

    files: dict[str, bytes]
    rows: list[dict]


@functools.lru_cache(maxsize=8)
def coarse_mesh(asset: FaceAsset, camera) -> tuple[LevelOfDetail, int]:
    """The asset's surfaces clustered to about a pixel of ``camera``'s grid (render/lod.py):
    the same look at a fraction of the triangles; ordered for occlusion culling, outer
    triangles first (render/occlusion.py). Returns the mesh and its number of occluders."""
    z = camera.distance - asset.pose.translation[2]
    pixel = z / camera.focal / float(np.mean(asset.pose.scale))  # model units per pixel
    vertices = asset.neutral[asset.keep]
    deltas = asset.deltas[:, asset.keep]
    if asset.photographed is not None:  # expression "photo": its offsets are one more
        deltas = np.concatenate([deltas, asset.photographed_offsets()[None, asset.keep]])
    lod = cluster(
        vertices, asset.triangles, asset.corner_uv, LOD_CELL_PIXELS * pixel, deltas=deltas
    )
    if asset.inner is None:
        return lod, len(lod.triangles)
    order, occluders = occlusion_order(
        vertices[lod.representatives], lod.triangles, asset.inner[lod.source]
    )
    lod = LevelOfDetail(
        representatives=lod.representatives,
        triangles=lod.triangles[order],
        corner_uv=lod.corner_uv[order],
        source=lod.source[order],
    )
    return lod, occluders


@functools.lru_cache(maxsize=8)
def mouth_cavity(asset: FaceAsset, camera) -> np.ndarray | None:
    """(T, 3) cavity depth of the triangle corners of the coarse mesh for ``camera``
    (:func:`coarse_mesh`; render/cavity.py: the mouth's interior lit through its opening),
    from the asset's neutral head; None without inner parts. Made once per asset and camera,
    as the coarse mesh is, not per chunk."""
    if asset.inner is None:
        return None
    lod = coarse_mesh(asset, camera)[0]
    local = np.full(len(asset.neutral), -1, np.int64)
    local[asset.keep] = np.arange(len(asset.keep))
    depth = cavity_depth(
        asset.neutral[asset.keep], asset.triangles, asset.inner, local[asset.contour.fixed]
    )
    return depth[lod.representatives][lod.triangles]


@functools.lru_cache(maxsize=8)
def render_texture(asset: FaceAsset, background: str, relit: bool) -> np.ndarray:
    """The texture the views are rendered with (:meth:`FaceAsset.texture_over`), as uint8
    when its values are exactly i / 255 (an asset's maps are saved as uint8): the renderer
    reads it as the same floats (render/texture.py) from a quarter of the memory, which the
    texture lookups of every pixel go through. Made once per worker."""
    texture = asset.texture_over(background, relit)
    quantised = np.rint(np.clip(texture, 0.0, 1.0) * 255.0).astype(np.uint8)
    return quantised if np.array_equal(UINT8_VALUES[quantised], texture) else texture


@functools.lru_cache(maxsize=8)
def carried_texture(asset: FaceAsset, background: str, relit: bool) -> np.ndarray:
    """:func:`render_texture` with its opacity floored (render.composite.floored_opacity):
    one render then gives the head with its opacity and drawn whole. Made once per worker."""
    return floored_opacity(render_texture(asset, background, relit))


@functools.lru_cache(maxsize=8)
def meshed_photo(
    asset: FaceAsset, camera, fine, weights: tuple, photographed: bool = False
) -> ImageMesh:
    """The photo's frame meshed on the asset's head with these expression ``weights`` (from
    the face as photographed with ``photographed``), seen
    by the output ``camera`` (dataset/meshing.py), on the coarse mesh of the ``fine`` grid
    (the one the images are rendered with): made once per worker, not per chunk. Only the
    photo's head region (what the plate removed) turns with the head; the room stays."""
    lod, _ = coarse_mesh(asset, fine)
    vertices = asset.vertices(weights, photographed)[asset.keep[lod.representatives]]
    head = core = None
    if asset.original is not None and asset.plate.shape == asset.original.shape:
        removed = removed_region(asset.plate, asset.original)
        head = head_share(removed, camera)
        core = head_share(head_core(removed), camera)
    return ImageMesh.of(vertices, lod.triangles, asset.pose, camera, head, core)


def image_name(identity: str, index: int, suffix: str, folder: str = "images") -> str:
    return f"{folder}/{identity}/{index:06d}.{suffix}"


def image_rng(seed: int, identity: str, index: int) -> np.random.Generator:
    """The random stream of one image (background, degradations)."""
    return np.random.default_rng([seed, zlib.crc32(identity.encode()), index])


def view_scene(
    asset: FaceAsset,
    view: View,
    camera,
    shadows: bool = False,
    ambient_share: float | None = None,
    relative_light: bool = False,
    relative_pose: bool = False,
    specular: float | None = 0.0,
) -> Scene:
    """The asset's fitted scene turned to the view's pose and lit from its light (casting
    shadows with ``shadows``).

    A view without a light direction (``View.as_photographed``) is lit from the fitted light's
    direction: the photo's own light, which stays put in the room while the head turns, as a
    studio's lamps do. ``relative_light``: the view's light azimuth and elevation are offsets
    from the fitted light's (none given: 0); the label records the direction used.
    ``relative_pose``: the view's yaw, pitch and roll are added to the fitted pose's (0, 0, 0:
    the photo's own pose, as a light experiment's images keep it); the label records the pose
    used.

    ``ambient_share`` s re-divides the fitted light: per channel, with T = I_a + I_dir the
    fitted ambient plus directional intensity (the brightness of a surface facing the light in
    eq 3.7), the view gets I_a = s T and I_dir = (1 - s) T, so the input photo's exposure
    stays while the light becomes as hard (s near 0: one flash in a dark room, like Extended
    Yale B) or as soft as asked. A view's own ``ambient`` / ``intensity`` win over both.

    ``specular``: the views' K_s of eq 3.7 (spec ``lights.specular``), with the fitted
    exponent n; None keeps the fitted K_s. The default is 0, matte: from one photo the fit uses
    the lobe as a nuisance (under a flash it often settles on a large K_s with an exponent n
    at its search's lower bound: a broad sheen, not skin's highlight). The albedo is the
    photo less that lobe, divided by the diffuse shading, so a matte view also lacks what the
    lobe explained at the input view, and shows no lobe that moves with the light; matte views
    are recognised at least as well (docs/validation.md)."""
    fitted = asset.lighting
    light = fitted.lights[0] if fitted.lights else DirectionalLight()
    ambient, intensity = fitted.ambient, light.intensity
    if ambient_share is not None:
        total = np.add(ambient, intensity)
        ambient = tuple(float(t) for t in ambient_share * total)
        intensity = tuple(float(t) for t in (1.0 - ambient_share) * total)
    intensity = intensity if view.intensity is None else (view.intensity,) * 3
    ambient = ambient if view.ambient is None else (view.ambient,) * 3
    azimuth, elevation = view.light_azimuth, view.light_elevation
    if view.as_photographed:
        azimuth, elevation = light.azimuth, light.elevation
    elif relative_light:
        azimuth = (light.azimuth + azimuth + 180.0) % 360.0 - 180.0
        elevation = float(np.clip(light.elevation + elevation, -90.0, 90.0))
    lighting = fitted.replace(
        ambient=ambient,
        spherical_harmonics=None,
        shadows=shadows,
        lights=(DirectionalLight(azimuth, elevation, intensity),),
        specular=fitted.specular if specular is None else float(specular),
    )
    yaw, pitch, roll = view.yaw, view.pitch, view.roll
    if relative_pose:
        fitted_pose = asset.pose
        yaw, pitch, roll = yaw + fitted_pose.yaw, pitch + fitted_pose.pitch, roll + fitted_pose.roll
    pose = Pose(
        yaw=yaw, pitch=pitch, roll=roll, translation=asset.pose.translation, scale=asset.pose.scale
    )
    return asset.scene.replace(pose=pose, camera=camera, lighting=lighting)


def shrunk_over(layer: Layer, image: np.ndarray, alpha: np.ndarray, factor: int) -> None:
    """A layer drawn on the grid ``factor`` times finer (the worn glasses' frame) over an
    image at the output grid (an edge-antialiased render; ``image`` and ``alpha`` changed in
    place): the layer's opacity o and premultiplied colour o c box filtered to the output
    grid, image = (1 - o) image + o c, alpha = max(alpha, o). Where the image is the same
    over a pixel's fine samples this is the box filter of :meth:`Layer.over` on the fine
    grid."""
    fine = layer.shown.shape
    opacity = np.zeros(fine, np.float32)
    opacity[layer.shown] = layer.opacity
    premultiplied = np.zeros(fine + (3,), np.float32)
    premultiplied[layer.shown] = layer.opacity[:, None] * layer.colour
    opacity, premultiplied = downsample(opacity, factor), downsample(premultiplied, factor)
    image *= 1.0 - opacity[..., None]
    image += premultiplied
    np.maximum(alpha, opacity, out=alpha)


def feathered(alpha: np.ndarray) -> np.ndarray:
    """Coverage softened one pixel inward (coverage times its 3x3 box blur): the silhouette
    blends into the background instead of a hard stair-stepped edge."""
    return alpha * cv2.blur(alpha, (3, 3), borderType=cv2.BORDER_REPLICATE)


@dataclass(frozen=True)
class ViewLandmarks:
    """The 68 landmarks of one render: ``xy`` (68, 2) in its pixels, ``depth`` (68,) along
    the viewing axis (cm), ``model`` (68, 3) the model-space points they are the projection
    of (cm; the posed expression's vertices)."""

    xy: np.ndarray
    depth: np.ndarray
    model: np.ndarray


def turned_frame(
    meshed: ImageMesh, pose: Pose, frame: np.ndarray, room: np.ndarray, with_matte: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """The photo's ``frame`` turned with the head to ``pose`` (what the head uncovers at a
    frame edge it reached: ``room``, the head-removed plate) and, ``with_matte``, its head
    matte (background.head_matte: the share of each pixel that is the head, not the room
    behind it), from one drawing of the frame's mesh."""
    turned = meshed.turned(pose)
    back = turned.warp(frame, room)
    if not with_matte:
        return back, None
    return back, head_matte(back, turned.head_share(), turned.region_share())


@dataclass(frozen=True)
class NeckPlane:
    """The plane through the chin and the nape, along the head's left-right axis, in the
    model's frame: ``point`` on it (the chin, cm) and its unit ``normal`` toward the crown.
    Below it lies the neck, whose frame behind is the body's (throat, collar and the
    photo's own neck, not in the head region)."""

    point: np.ndarray
    normal: np.ndarray

    @classmethod
    def of(cls, vertices: np.ndarray, landmarks: np.ndarray) -> NeckPlane | None:
        """From the model's ``vertices`` (N, 3; x to the head's left-right, y up, z forward)
        and its 68 fixed landmark vertices' ids: the nape is the vertex farthest back among
        those within ``NAPE_BAND`` cm of the height of the nose's base (landmark 33) and of
        the mid-plane (the nose bridge's x, landmark 27); None where the mesh has none
        there (a face without the back of its head)."""
        v = np.asarray(vertices, np.float64)
        chin, nose_base, bridge = v[landmarks[8]], v[landmarks[33]], v[landmarks[27]]
        near = (np.abs(v[:, 1] - nose_base[1]) < NAPE_BAND) & (
            np.abs(v[:, 0] - bridge[0]) < NAPE_BAND
        )
        if not near.any():
            return None
        nape = v[near][np.argmin(v[near, 2])]
        if nape[2] >= chin[2] - NAPE_BAND:  # nothing behind the face
            return None
        normal = np.cross(nape - chin, (1.0, 0.0, 0.0))
        normal /= np.linalg.norm(normal)
        if normal @ (bridge - chin) < 0:
            normal = -normal
        return cls(chin, normal)

    def above(
        self, zbuffer: np.ndarray, scene: Scene, where: np.ndarray | None = None
    ) -> np.ndarray:
        """(H, W) float32: per pixel of a render at ``scene`` (its ``zbuffer``, depth along
        the viewing axis; +inf where empty), how far its surface point lies above the
        plane, as a ramp from 0 at the plane to 1 ``NECK_RAMP`` cm above it (0 where
        empty, and outside ``where`` when given). The point: the pixel unprojected by the
        scene's camera (projection.py's eq 3.8-3.10 inverted: p_x = (x - cx) d / f for the
        perspective camera, d its depth; p_z = D - d), taken to the model's frame by the
        pose's inverse."""
        camera, pose = scene.camera, scene.pose
        h, w = zbuffer.shape
        wanted = np.isfinite(zbuffer) if where is None else np.isfinite(zbuffer) & where
        rows, cols = np.nonzero(wanted)
        depth = zbuffer[rows, cols].astype(np.float64)
        cx, cy = camera.center
        distance = float(camera.distance)
        if camera.projection == "perspective":
            per_pixel = depth / camera.focal
        elif camera.projection == "weak_perspective":
            per_pixel = np.full_like(depth, (distance - pose.translation[2]) / camera.focal)
        else:
            per_pixel = np.full_like(depth, distance / camera.focal)
        world = np.stack(
            [(cols - cx) * per_pixel, (cy - rows) * per_pixel, distance - depth], axis=1
        )
        model = (world - np.asarray(pose.translation)) @ np.linalg.inv(pose_matrix(pose)).T
        out = np.zeros((h, w), np.float32)
        out[rows, cols] = np.clip((model - self.point) @ self.normal / NECK_RAMP, 0.0, 1.0)
        return out


def room_behind(
    matte: np.ndarray | None, neck: NeckPlane | None, zbuffer: np.ndarray, scene: Scene, fine
) -> np.ndarray | None:
    """(H, W) float32 on the ``fine`` grid (the render's; ``zbuffer`` and ``scene`` its
    own): the share q of each pixel of the frame turned with the head that is the room
    rather than the head, 1 - m with m the turned frame's head ``matte`` on the output grid
    (background.head_matte), above the ``neck`` plane and 0 below it, where the frame behind
    is the body (throat and collar, the photo's own neck: so the neck keeps the photo's
    width); None without a head region or a neck plane. Where q is 1 the head is drawn
    whole (render.composite.drawn_over_room): the back of a head of short hair, which the
    photo did not see and the turned frame does not cover, is the model's, not the room; so
    is room the photo showed inside the fitted outline (a model wider than the person), as
    under a given light (texture/opacity.py: texels that saw the room are drawn).

    The matte, not the head region's share: turned with the head, the share is only as
    sharp as the frame's anchor mesh, whose triangles stretch across the gap the head
    uncovers with shares between 1 and 0, and the back of the head was drawn half seen
    through over the wall (a grey helmet); the matte lets the colour decide there."""
    if matte is None or neck is None:
        return None
    room = cv2.resize(1.0 - matte, (fine.width, fine.height), interpolation=cv2.INTER_LINEAR)
    room[room < ROOM_LEAST] = 0.0  # the matte's softened tail inside the head
    return room * neck.above(zbuffer, scene, room > 0)


def view_landmarks(asset: FaceAsset, vertices: np.ndarray, scene: Scene) -> ViewLandmarks:
    """The 68 landmarks of a render, the jaw on the visible outline (the markup's
    convention) for turned heads."""
    corr = asset.contour.correspondence(vertices, scene.pose, scene.camera)
    model = vertices[corr.vertices]
    p = project_view(model, scene.pose, scene.camera)
    return ViewLandmarks(p.xy, p.depth, np.asarray(model, np.float32))


def landmarks_visible(
    xy: np.ndarray, depth: np.ndarray, zbuffer: np.ndarray, ss: int = 1
) -> np.ndarray:
    """Which landmarks the render shows (68,) bool: inside the image and not behind the
    rendered surface, d <= z + VISIBLE_TOLERANCE_CM with z the farthest depth of the
    z-buffer's 3 x 3 pixels around the point (``zbuffer`` on the grid ``ss`` times finer than
    ``xy``; +inf where empty, so a point on the outline, beside the background, is seen)."""
    h, w = zbuffer.shape
    fine = np.rint((np.asarray(xy, np.float64) + 0.5) * ss - 0.5).astype(int)
    inside = (fine[:, 0] >= 0) & (fine[:, 0] < w) & (fine[:, 1] >= 0) & (fine[:, 1] < h)
    padded = np.pad(zbuffer, 1, mode="edge")
    x, y = np.clip(fine[:, 0], 0, w - 1) + 1, np.clip(fine[:, 1], 0, h - 1) + 1
    around = np.max([padded[y + dy, x + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)
    return inside & (np.asarray(depth) <= around + VISIBLE_TOLERANCE_CM)


def _maps(renderer: Renderer, vertices: np.ndarray, scene: Scene, ss: int):
    """Depth (uint16, 1/100 cm) and normal (RGB, n * 0.5 + 0.5) maps at the output size, from
    the mesh the image was rendered with (so they share its silhouette): its raster alone on
    the rendering grid, nothing shaded."""
    fine = scene.replace(camera=scene.camera.scaled(ss)) if ss > 1 else scene
    raster = renderer.raster(vertices, fine)
    # nearest-sample downsampling: averaged depths and normals across an edge mean nothing
    pick = (slice(ss // 2, None, ss), slice(ss // 2, None, ss))
    raster = Raster(raster.depth[pick], raster.triangle[pick], raster.barycentric[pick])
    world = project_view(vertices, fine.pose, fine.camera).world
    depth = np.where(raster.mask, raster.depth, 0.0)
    pixel_normals = surface_normals(raster, world, renderer.triangles)
    depth16 = np.clip(np.rint(depth * DEPTH_UNITS_PER_CM), 0, 65535).astype(np.uint16)
    normal_rgb = np.where((depth > 0)[..., None], pixel_normals * 0.5 + 0.5, 0.0)
    return depth16, normal_rgb.astype(np.float32)


def render_chunk(
    asset: FaceAsset, views: list[tuple[int, View]], settings: RenderSettings
) -> ChunkResult:
    """Render ``views`` (image index, view) of ``asset``."""
    size, ss = settings.size, settings.supersample
    # edge antialiasing: the kernel resolves the fine grid itself, shading it at the outline
    edges = ss if ss > 1 and settings.antialiasing == "edge" else 1
    camera = asset.camera(size, settings.projection, settings.distance)
    fine = camera.scaled(ss) if ss > 1 else camera
    lod, occluders = coarse_mesh(asset, fine)
    renderer = make_renderer(
        lod.triangles, lod.corner_uv, occluders=occluders, cavity=mouth_cavity(asset, fine)
    )
    rendered_vertices = asset.keep[lod.representatives]  # the coarse mesh in the full model
    plate = None  # the photo's frame behind the head: removed from it, or as photographed
    if settings.background == "photo":
        plate = asset.plate_at(size)
    elif settings.background == "original":
        plate = asset.original_at(size)
    # what a head turned away from a frame edge it reached uncovers (dataset/meshing.py)
    room = asset.plate_at(size) if settings.background == "original" else None
    wants_maps = "depth" in settings.outputs or "normals" in settings.outputs
    fitted_light = asset.lighting.lights[0] if asset.lighting.lights else DirectionalLight()
    photo_direction = (fitted_light.azimuth, fitted_light.elevation)  # where relit starts from
    fitted_total = np.add(asset.lighting.ambient, fitted_light.intensity)
    photo_share = tuple(  # the fitted split: what lit the photo's frame (background.relit)
        float(a / t) if t > 0 else 1.0
        for a, t in zip(asset.lighting.ambient, fitted_total, strict=True)
    )
    glasses = asset.glasses if settings.glasses_worn else None
    photo_fine = asset.original_in(fine) if glasses is not None else None
    files: dict[str, bytes] = {}
    rows: list[dict] = []
    groups: dict[tuple, list[tuple[int, View]]] = {}
    for item in views:
        expression = item[1].expression
        key = (expression.photographed, expression.weights, settings.relit_for(item[1]))
        groups.setdefault(key, []).append(item)
    for (photographed, weights, background_relit), members in groups.items():
        relit_original = background_relit and settings.background == "original"
        vertices = asset.vertices(weights, photographed)
        coarse = vertices[rendered_vertices]
        marks_of_pose: dict[tuple, dict] = {}  # the grid repeats each pose per light
        maps_of_pose: dict[tuple, tuple] = {}  # depth and normals: the same under every light
        normals_of_pose: dict[tuple, np.ndarray] = {}  # behind a relit original: normals
        frames_of_pose: dict[tuple, tuple] = {}  # an original turned with the head, its matte
        glasses_of_pose: dict[tuple, Layer | None] = {}  # the worn glasses' frame
        rooms_of_pose: dict[tuple, np.ndarray | None] = {}  # the room behind the turned head
        scenes = [settings.scene(asset, v, camera) for _, v in members]
        meshed = None  # the photo's frame turned with the head (background original)
        if settings.background == "original":
            meshed = meshed_photo(asset, camera, fine, weights, photographed)
        texture = render_texture(asset, settings.background, background_relit)
        # over the meshed photo the texture's opacity lets the frame show; its floored copy
        # gives the head drawn whole from the same render, for the room the turned frame
        # uncovers behind the head (render.composite.drawn_over_room)
        carried = meshed is not None and texture.shape[2] == 4
        neck = NeckPlane.of(vertices, asset.contour.fixed) if carried else None
        images, coverage, depths = renderer.render_batch(
            coarse,
            [s.replace(camera=fine) for s in scenes],
            texture=carried_texture(asset, settings.background, background_relit)
            if carried
            else texture,
            with_depth=True,
            edge_antialiasing=edges,
        )
        for (index, v), scene, image, alpha, zbuffer in zip(
            members, scenes, images, coverage, depths, strict=True
        ):
            rng = image_rng(settings.seed, asset.identity, index) if settings.random else None
            pose_key = (scene.pose.yaw, scene.pose.pitch, scene.pose.roll)
            if pose_key not in marks_of_pose:  # the grid repeats each pose per light
                marks = view_landmarks(asset, vertices, scene)
                seen = landmarks_visible(marks.xy, marks.depth, zbuffer, ss)
                marks_of_pose[pose_key] = pose_labels(marks, seen, scene.pose)
            if meshed is not None and pose_key not in frames_of_pose:
                frames_of_pose[pose_key] = turned_frame(
                    meshed, scene.pose, plate, room, carried or relit_original
                )
            if carried:
                if pose_key not in rooms_of_pose:
                    matte = frames_of_pose[pose_key][1] if meshed.head is not None else None
                    behind = room_behind(matte, neck, zbuffer, scene.replace(camera=fine), fine)
                    if behind is not None and edges > 1:  # the render is on the output grid
                        behind = downsample(behind, ss)
                    rooms_of_pose[pose_key] = behind
                image, alpha = drawn_over_room(image, alpha, rooms_of_pose[pose_key])
            if glasses is not None:
                if pose_key not in glasses_of_pose:
                    glasses_of_pose[pose_key] = glasses.layer(
                        photo_fine, zbuffer, asset.pose, scene.pose, fine
                    )
                if glasses_of_pose[pose_key] is not None and edges > 1:
                    shrunk_over(glasses_of_pose[pose_key], image, alpha, ss)
                elif glasses_of_pose[pose_key] is not None:
                    glasses_of_pose[pose_key].over(image, alpha)
            if edges == 1:
                image, alpha = downsample(image, ss), downsample(alpha, ss)
            if ss == 1:
                soft = feathered(alpha)
                image *= (soft / np.maximum(alpha, 1e-6))[..., None]
                alpha = soft
            if meshed is not None:  # the photo's frame turned with the head
                back = frames_of_pose[pose_key][0]
            else:
                back = background(
                    settings.background,
                    (camera.height, camera.width),
                    rng,
                    plate,
                    settings.colour,
                    settings.background_images,
                )
            if (relit_original or wants_maps) and pose_key not in maps_of_pose:
                maps_of_pose[pose_key] = _maps(renderer, coarse, scene, ss)
            if background_relit:
                normals = matte = None  # the plate: a wall facing the camera
                if relit_original:  # the photo's head beyond the model
                    if pose_key not in normals_of_pose:
                        depth, rgb = maps_of_pose[pose_key]
                        normals_of_pose[pose_key] = outline_normals(rgb * 2.0 - 1.0, depth > 0)
                    normals, matte = normals_of_pose[pose_key], frames_of_pose[pose_key][1]
                back = relit(back, scene.lighting, photo_direction, normals, photo_share, matte)
            image = over(image, alpha, back)
            applied = Applied()
            if settings.degradation.active:
                applied = draw(settings.degradation, rng)
                image = degrade(image, applied, rng)
            name = image_name(asset.identity, index, settings.format)
            files[name] = encode_image(image, "." + settings.format, settings.jpeg_quality)
            row = label_row(
                name, asset, index, v, scene, marks_of_pose[pose_key], applied, settings.seed
            )
            if "mask" in settings.outputs:
                row["mask_file"] = image_name(asset.identity, index, "png", "masks")
                files[row["mask_file"]] = encode_image(to_uint8(alpha), ".png")
            if wants_maps:
                depth, normals = maps_of_pose[pose_key]
                if "depth" in settings.outputs:
                    row["depth_file"] = image_name(asset.identity, index, "png", "depth")
                    files[row["depth_file"]] = encode_image(depth, ".png")
                if "normals" in settings.outputs:
                    row["normals_file"] = image_name(asset.identity, index, "png", "normals")
                    files[row["normals_file"]] = encode_image(normals, ".png")
            rows.append(row)
    rows.sort(key=lambda r: r["index"])
    return ChunkResult(files, rows)


def expression_weights(asset: FaceAsset, view: View) -> dict[str, float]:
    """The blendshape weights a view was rendered with: expression ``photo`` labels the
    identity's fitted weights."""
    weights = dict(asset.photographed_weights) if view.expression.photographed else {}
    for name, w in view.expression.weights:
        weights[name] = weights.get(name, 0.0) + w
    return weights


def pose_labels(marks: ViewLandmarks, seen: np.ndarray, pose: Pose) -> dict:
    """The label columns of the images of one pose (and expression), made once for all of
    its lights: the landmarks, which are seen, their model points, the face box and the
    rotation."""
    lo, hi = marks.xy.min(axis=0), marks.xy.max(axis=0)
    return {
        "landmarks": marks.xy.tolist(),
        "landmarks_visible": seen.tolist(),
        "landmarks_3d": marks.model.tolist(),
        "face_box": [float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1])],
        "rotation": rotation_matrix(pose.yaw, pose.pitch, pose.roll).tolist(),
    }


def label_row(
    name: str,
    asset: FaceAsset,
    index: int,
    v: View,
    scene: Scene,
    of_pose: dict,
    applied: Applied,
    seed: int,
) -> dict:
    """The labels of one image (metadata.csv columns first, then the manifest's; their
    types and units: writer.manifest_schema); ``of_pose``: its pose's (:func:`pose_labels`)."""
    lighting = scene.lighting
    pose, camera = scene.pose, scene.camera
    return {
        "file_name": name,
        "identity": asset.identity,
        "yaw": scene.pose.yaw,
        "pitch": scene.pose.pitch,
        "roll": scene.pose.roll,
        "light_azimuth": lighting.lights[0].azimuth,
        "light_elevation": lighting.lights[0].elevation,
        "expression": v.expression.name,
        "source": asset.source,
        "seed": seed,
        "index": index,
        "kind": v.kind,
        "group": v.group,
        "fit": asset.fit,
        "ambient": float(np.mean(lighting.ambient)),
        "intensity": float(np.mean(lighting.lights[0].intensity)),
        "expression_weights": [
            {"key": k, "value": w} for k, w in expression_weights(asset, v).items()
        ],
        "landmarks": of_pose["landmarks"],
        "landmarks_visible": of_pose["landmarks_visible"],
        "landmarks_3d": of_pose["landmarks_3d"],
        "face_box": of_pose["face_box"],
        "camera_projection": camera.projection,
        "camera_focal": camera.focal,
        "camera_center": list(camera.center),
        "camera_distance": camera.distance,
        "rotation": of_pose["rotation"],
        "scale": list(pose.scale),
        "translation": list(pose.translation),
        "blur": applied.blur,
        "noise": applied.noise,
        "jpeg": applied.jpeg,
        "downscale": applied.downscale,
    }

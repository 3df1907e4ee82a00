"""The numba renderer backend (``backend="numba"``, render/backend.py's interface): single
images and batches on the CPU.

One fused kernel per image: rasterize (``raster.rasterize_into``), then for each covered pixel
interpolate the normal (Phong shading: per-pixel normals), the albedo (per-vertex colour or a
bilinear UV texture lookup) and, for the perspective camera, the view direction, and apply
eq 3.7 (``shading.shading_terms_into``). A texture with a fourth channel gives each pixel its
opacity o: coverage o and colour o * shaded (premultiplied, like a supersampled edge). The
batched kernel runs many parameter sets over one topology in parallel (``prange``), for the
optimizer's populations, and with edge antialiasing (``_render_edges_into``) shades the
silhouette's pixels from a finer grid and every other pixel once. Both kernels shade by the
one loop ``_shade_into``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from ..geometry.normals import _vertex_normals_into, vertex_normals
from ..geometry.projection import PROJECTION_CODES, pose_matrix, project_into, view
from ..kernels import KERNEL_OPTIONS
from ..scene import Camera, Scene
from .backend import Albedo, Drawing, Renderer, batch_camera, edge_factor
from .raster import Raster, empty_buffers, rasterize_into
from .shading import LightingArrays, shading_terms_into
from .shadow import lit_fraction, shadow_map_into
from .texture import bilinear_into


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _shade_into(
    world,
    normals,
    triangles,
    occluders,
    corner_uv,
    cavity,
    texture,
    colours,
    use_texture,
    perspective,
    camera_z,
    ambient,
    directions,
    intensities,
    ks,
    shininess,
    sh,
    use_sh,
    shadow_size,
    image,
    coverage,
    tri_buf,
    bary_buf,
):
    """Shade every covered sample of the raster buffers (``tri_buf`` >= 0) into ``image``
    (premultiplied colour, clipped to [0, 1]) and ``coverage``, both cleared first: the
    interpolated normal (Phong shading), albedo (per-vertex colour or a bilinear UV texture
    lookup) and, for the perspective camera, view direction, lit by eq 3.7
    (``shading.shading_terms_into``); ``shadow_size`` > 0: the lights cast shadows, from depth
    maps of that many texels a side; ``cavity`` (T, 3), the cavity depth of each triangle's
    corners (none: shape (0, 3)), lights the mouth's interior through its opening
    (render/cavity.py). The one shading loop of both kernels."""
    image[:] = 0.0
    coverage[:] = 0.0
    height, width = tri_buf.shape
    albedo = np.empty(4, dtype=np.float32)  # RGB and, with a 4-channel texture, opacity
    diffuse = np.empty(3, dtype=np.float32)
    specular = np.empty(3, dtype=np.float32)
    n_lights = directions.shape[0] if shadow_size > 0 else 0
    lit = np.ones(directions.shape[0], dtype=np.float32)
    side = max(shadow_size, 1)
    shadow_maps = np.empty((n_lights, side, side), dtype=np.float32)
    light_xy = np.empty((n_lights, world.shape[0], 2), dtype=np.float32)
    light_depth = np.empty((n_lights, world.shape[0]), dtype=np.float32)
    texels = np.empty(n_lights, dtype=np.float64)
    has_cavity = cavity.shape[0] > 0
    unshadowed = np.ones(directions.shape[0], dtype=np.float32)
    opening = np.empty(3, dtype=np.float32)  # the light through the mouth's opening
    opening_specular = np.empty(3, dtype=np.float32)
    if n_lights:
        map_triangles = np.empty((side, side), dtype=np.int32)
        map_bary = np.empty((side, side, 3), dtype=np.float32)
        for j in range(n_lights):
            texels[j] = shadow_map_into(
                world,
                triangles,
                occluders,
                directions[j, 0],
                directions[j, 1],
                directions[j, 2],
                light_xy[j],
                light_depth[j],
                shadow_maps[j],
                map_triangles,
                map_bary,
            )
    for row in range(height):
        for col in range(width):
            t = tri_buf[row, col]
            if t < 0:
                continue
            b0 = bary_buf[row, col, 0]
            b1 = bary_buf[row, col, 1]
            b2 = bary_buf[row, col, 2]
            i0 = triangles[t, 0]
            i1 = triangles[t, 1]
            i2 = triangles[t, 2]
            nx = b0 * normals[i0, 0] + b1 * normals[i1, 0] + b2 * normals[i2, 0]
            ny = b0 * normals[i0, 1] + b1 * normals[i1, 1] + b2 * normals[i2, 1]
            nz = b0 * normals[i0, 2] + b1 * normals[i1, 2] + b2 * normals[i2, 2]
            length = np.sqrt(nx * nx + ny * ny + nz * nz)
            if length > 0.0:
                nx /= length
                ny /= length
                nz /= length
            vx = 0.0
            vy = 0.0
            vz = 1.0
            opacity = 1.0
            if perspective:
                vx = -(b0 * world[i0, 0] + b1 * world[i1, 0] + b2 * world[i2, 0])
                vy = -(b0 * world[i0, 1] + b1 * world[i1, 1] + b2 * world[i2, 1])
                vz = camera_z - (b0 * world[i0, 2] + b1 * world[i1, 2] + b2 * world[i2, 2])
                length = np.sqrt(vx * vx + vy * vy + vz * vz)
                vx /= length
                vy /= length
                vz /= length
            if use_texture:
                u = b0 * corner_uv[t, 0, 0] + b1 * corner_uv[t, 1, 0] + b2 * corner_uv[t, 2, 0]
                v = b0 * corner_uv[t, 0, 1] + b1 * corner_uv[t, 1, 1] + b2 * corner_uv[t, 2, 1]
                bilinear_into(texture, u, v, albedo)
                if texture.shape[2] > 3:
                    opacity = min(max(albedo[3], 0.0), 1.0)
            else:
                for k in range(3):
                    albedo[k] = b0 * colours[i0, k] + b1 * colours[i1, k] + b2 * colours[i2, k]
            for j in range(n_lights):
                cos_to_light = nx * directions[j, 0] + ny * directions[j, 1] + nz * directions[j, 2]
                if cos_to_light > 0.0:
                    lit[j] = lit_fraction(
                        b0 * light_xy[j, i0, 0] + b1 * light_xy[j, i1, 0] + b2 * light_xy[j, i2, 0],
                        b0 * light_xy[j, i0, 1] + b1 * light_xy[j, i1, 1] + b2 * light_xy[j, i2, 1],
                        b0 * light_depth[j, i0] + b1 * light_depth[j, i1] + b2 * light_depth[j, i2],
                        cos_to_light,
                        shadow_maps[j],
                        texels[j],
                    )
            shading_terms_into(
                nx,
                ny,
                nz,
                vx,
                vy,
                vz,
                ambient,
                directions,
                intensities,
                ks,
                shininess,
                sh,
                use_sh,
                lit,
                diffuse,
                specular,
            )
            if has_cavity:
                w = b0 * cavity[t, 0] + b1 * cavity[t, 1] + b2 * cavity[t, 2]
                if w > 0.0:
                    # inside the mouth: lit through its opening, seen along V (cavity.py)
                    shading_terms_into(
                        vx,
                        vy,
                        vz,
                        vx,
                        vy,
                        vz,
                        ambient,
                        directions,
                        intensities,
                        ks,
                        shininess,
                        sh,
                        use_sh,
                        unshadowed,
                        opening,
                        opening_specular,
                    )
                    for k in range(3):
                        diffuse[k] = (1.0 - w) * diffuse[k] + w * opening[k]
                        specular[k] *= 1.0 - w
            coverage[row, col] = opacity
            for k in range(3):
                shaded = min(max(albedo[k] * diffuse[k] + specular[k], 0.0), 1.0)
                image[row, col, k] = opacity * shaded


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _render_into(
    xy,
    depth,
    world,
    normals,
    triangles,
    occluders,
    corner_uv,
    cavity,
    texture,
    colours,
    use_texture,
    perspective,
    cull_back,
    camera_z,
    ambient,
    directions,
    intensities,
    ks,
    shininess,
    sh,
    use_sh,
    shadow_size,
    image,
    coverage,
    depth_buf,
    tri_buf,
    bary_buf,
):
    """Clear the buffers, rasterize, and shade every covered pixel (:func:`_shade_into`)."""
    depth_buf[:] = np.inf
    tri_buf[:] = -1
    rasterize_into(
        xy, depth, triangles, occluders, perspective, cull_back, depth_buf, tri_buf, bary_buf
    )
    _shade_into(
        world,
        normals,
        triangles,
        occluders,
        corner_uv,
        cavity,
        texture,
        colours,
        use_texture,
        perspective,
        camera_z,
        ambient,
        directions,
        intensities,
        ks,
        shininess,
        sh,
        use_sh,
        shadow_size,
        image,
        coverage,
        tri_buf,
        bary_buf,
    )


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _render_edges_into(
    xy,
    depth,
    factor,
    world,
    normals,
    triangles,
    occluders,
    corner_uv,
    cavity,
    texture,
    colours,
    use_texture,
    perspective,
    cull_back,
    camera_z,
    ambient,
    directions,
    intensities,
    ks,
    shininess,
    sh,
    use_sh,
    shadow_size,
    image,
    coverage,
    depth_buf,
    tri_buf,
    bary_buf,
):
    """Edge antialiasing: the mesh rasterized on the sample grid (``xy``, ``depth`` and the
    buffers, ``factor`` times finer than ``image`` and ``coverage``) and on the output grid;
    each output pixel whose centre sample and ``factor`` x ``factor`` fine samples all agree
    on coverage is shaded once, at its centre; the others (the silhouette's pixels) are the
    mean of their fine samples, shaded, as supersampling would give them. The output grid's
    pixel centres lie at x = (x_fine + 1/2) / factor - 1/2 (``Camera.scaled``). Both passes
    shade by :func:`_shade_into`, each sample it does not need hidden from it."""
    depth_buf[:] = np.inf
    tri_buf[:] = -1
    rasterize_into(
        xy, depth, triangles, occluders, perspective, cull_back, depth_buf, tri_buf, bary_buf
    )
    height, width = coverage.shape
    centre_xy = np.empty_like(xy)
    inv = np.float32(1.0 / factor)
    for i in range(xy.shape[0]):
        centre_xy[i, 0] = (xy[i, 0] + np.float32(0.5)) * inv - np.float32(0.5)
        centre_xy[i, 1] = (xy[i, 1] + np.float32(0.5)) * inv - np.float32(0.5)
    centre_depth = np.full((height, width), np.inf, dtype=np.float32)
    centre_tri = np.full((height, width), -1, dtype=np.int32)
    centre_bary = np.empty((height, width, 3), dtype=np.float32)
    rasterize_into(
        centre_xy,
        depth,
        triangles,
        occluders,
        perspective,
        cull_back,
        centre_depth,
        centre_tri,
        centre_bary,
    )
    samples = factor * factor
    outline = np.zeros((height, width), dtype=np.bool_)
    fine_tri = tri_buf.copy()  # the fine samples shaded: those of the outline's pixels
    for row in range(height):
        for col in range(width):
            covered = 0
            for i in range(factor):
                for j in range(factor):
                    if tri_buf[row * factor + i, col * factor + j] >= 0:
                        covered += 1
            t = centre_tri[row, col]
            if (covered == samples and t >= 0) or (covered == 0 and t < 0):
                for i in range(factor):
                    for j in range(factor):
                        fine_tri[row * factor + i, col * factor + j] = -1
            else:
                outline[row, col] = True
                centre_tri[row, col] = -1
    fine_image = np.empty(tri_buf.shape + (3,), dtype=np.float32)
    fine_coverage = np.empty(tri_buf.shape, dtype=np.float32)
    _shade_into(
        world,
        normals,
        triangles,
        occluders,
        corner_uv,
        cavity,
        texture,
        colours,
        use_texture,
        perspective,
        camera_z,
        ambient,
        directions,
        intensities,
        ks,
        shininess,
        sh,
        use_sh,
        shadow_size,
        fine_image,
        fine_coverage,
        fine_tri,
        bary_buf,
    )
    _shade_into(
        world,
        normals,
        triangles,
        occluders,
        corner_uv,
        cavity,
        texture,
        colours,
        use_texture,
        perspective,
        camera_z,
        ambient,
        directions,
        intensities,
        ks,
        shininess,
        sh,
        use_sh,
        shadow_size,
        image,
        coverage,
        centre_tri,
        centre_bary,
    )
    inv_samples = 1.0 / samples
    for row in range(height):
        for col in range(width):
            if not outline[row, col]:
                continue
            for k in range(4):
                total = 0.0
                for i in range(factor):
                    for j in range(factor):
                        r = row * factor + i
                        c = col * factor + j
                        total += fine_coverage[r, c] if k == 3 else fine_image[r, c, k]
                if k == 3:
                    coverage[row, col] = total * inv_samples
                else:
                    image[row, col, k] = total * inv_samples


@numba.njit(cache=True, **KERNEL_OPTIONS)
def _transform_normals_into(model_normals, M, out):
    """Unit normals M n (M = R S^-1, the inverse transpose of the pose's linear part)."""
    for i in range(model_normals.shape[0]):
        x, y, z = model_normals[i, 0], model_normals[i, 1], model_normals[i, 2]
        nx = M[0, 0] * x + M[0, 1] * y + M[0, 2] * z
        ny = M[1, 0] * x + M[1, 1] * y + M[1, 2] * z
        nz = M[2, 0] * x + M[2, 1] * y + M[2, 2] * z
        length = np.sqrt(nx * nx + ny * ny + nz * nz)
        if length > 0.0:
            length = 1.0 / length
        out[i, 0] = nx * length
        out[i, 1] = ny * length
        out[i, 2] = nz * length


@numba.njit(cache=True, parallel=True, **KERNEL_OPTIONS)
def _render_batch_into(
    vertices,
    R,
    translation,
    z_avg,
    focal,
    cx,
    cy,
    projection_code,
    triangles,
    occluders,
    corner_uv,
    cavity,
    texture,
    colours,
    use_texture,
    cull_back,
    camera_z,
    ambient,
    directions,
    intensities,
    ks,
    shininess,
    sh,
    use_sh,
    shadow_size,
    model_normals,
    normal_maps,
    xy,
    depth,
    world,
    normals,
    edge_factor,
    image,
    coverage,
    depth_buf,
):
    """Render each member of a batch (``render_batch``); ``edge_factor`` > 1: with edge
    antialiasing (:func:`_render_edges_into`), ``image`` and ``coverage`` that many times
    coarser than ``depth_buf``."""
    height, width = depth_buf.shape[1:]
    for b in numba.prange(vertices.shape[0]):
        # a member's triangle ids and barycentrics are its own (not returned): a buffer of
        # one image, not of the batch, stays in the caches
        tri_buf = np.empty((height, width), np.int32)
        bary_buf = np.empty((height, width, 3), np.float32)
        project_into(
            vertices[b],
            R[b],
            translation[b],
            focal,
            cx,
            cy,
            camera_z,
            projection_code,
            z_avg[b],
            world[b],
            xy[b],
            depth[b],
        )
        if model_normals.shape[0] > 0:
            _transform_normals_into(model_normals, normal_maps[b], normals[b])
        else:
            _vertex_normals_into(world[b], triangles, normals[b])
        if edge_factor > 1:
            _render_edges_into(
                xy[b],
                depth[b],
                edge_factor,
                world[b],
                normals[b],
                triangles,
                occluders,
                corner_uv,
                cavity,
                texture,
                colours[b],
                use_texture,
                projection_code == 2,
                cull_back,
                camera_z,
                ambient[b],
                directions[b],
                intensities[b],
                ks[b],
                shininess[b],
                sh[b],
                use_sh[b],
                shadow_size[b],
                image[b],
                coverage[b],
                depth_buf[b],
                tri_buf,
                bary_buf,
            )
        else:
            _render_into(
                xy[b],
                depth[b],
                world[b],
                normals[b],
                triangles,
                occluders,
                corner_uv,
                cavity,
                texture,
                colours[b],
                use_texture,
                projection_code == 2,
                cull_back,
                camera_z,
                ambient[b],
                directions[b],
                intensities[b],
                ks[b],
                shininess[b],
                sh[b],
                use_sh[b],
                shadow_size[b],
                image[b],
                coverage[b],
                depth_buf[b],
                tri_buf,
                bary_buf,
            )


def _shadow_size(light: LightingArrays, camera: Camera) -> int:
    """Texels a side of the shadow maps: the rendering grid's width (the head covers about
    as many texels from the light as pixels from the camera), 0 without shadows."""
    return int(np.clip(camera.width, 64, 2048)) if light.shadows else 0


def _kernel_albedo(albedo: Albedo) -> tuple[np.ndarray, np.ndarray, bool]:
    """The kernels' albedo arguments: texture, colours (placeholders for the unused one) and
    whether the texture is used."""
    if albedo.texture is not None:
        return albedo.texture, np.zeros((1, 3), np.float32), True
    return np.zeros((1, 1, 3), np.float32), albedo.colours, False


class MeshRenderer(Renderer):
    """The numba backend: one fused CPU kernel per image (module docstring), many images of a
    batch in parallel over numba's threads."""

    def draw(self, vertices: np.ndarray, scene: Scene, albedo: Albedo) -> Drawing:
        camera = scene.camera
        projected = view(vertices, scene.pose, camera)
        normals = vertex_normals(projected.world, self.triangles)
        texture_arr, colour_arr, use_texture = _kernel_albedo(albedo)
        light = LightingArrays.of(scene.lighting)
        image = np.empty((camera.height, camera.width, 3), dtype=np.float32)
        coverage = np.empty((camera.height, camera.width), dtype=np.float32)
        depth_buf, tri_buf, bary_buf = empty_buffers(camera.height, camera.width)
        _render_into(
            projected.xy,
            projected.depth,
            projected.world,
            normals,
            self.triangles,
            self.occluders,
            self.corner_uv,
            self.cavity,
            texture_arr,
            colour_arr,
            use_texture,
            camera.projection == "perspective",
            self.cull_back,
            np.float32(camera.distance),
            light.ambient,
            light.directions,
            light.intensities,
            light.specular,
            light.shininess,
            light.sh,
            light.use_sh,
            _shadow_size(light, camera),
            image,
            coverage,
            depth_buf,
            tri_buf,
            bary_buf,
        )
        raster = Raster(depth=depth_buf, triangle=tri_buf, barycentric=bary_buf)
        return Drawing(image=image, coverage=coverage, raster=raster, projected=projected)

    def render_batch(
        self,
        vertices: np.ndarray,
        scenes: Sequence[Scene],
        colours: np.ndarray | None = None,
        texture: np.ndarray | None = None,
        with_depth: bool = False,
        edge_antialiasing: int = 1,
    ) -> tuple[np.ndarray, ...]:
        """:meth:`Renderer.render_batch`; the batch is split over numba's threads
        (``NUMBA_NUM_THREADS``)."""
        scenes = list(scenes)
        batch = len(scenes)
        camera = batch_camera(scenes)
        factor = edge_factor(camera, edge_antialiasing)
        vertices = np.asarray(vertices, dtype=np.float32)
        R = np.stack([pose_matrix(s.pose) for s in scenes]).astype(np.float32)
        if vertices.ndim == 2:
            # one shape for the whole batch (a dataset's views): its normals once, in model
            # space, mapped per member by the inverse transpose of R S, i.e. R S^-1 (the
            # area-weighted vertex normal transforms like every face normal: by cof(R S))
            model_normals = vertex_normals(vertices, self.triangles).astype(np.float32)
            scales = np.array([s.pose.scale for s in scenes], np.float32)
            normal_maps = R / np.square(scales)[:, None, :]  # (R S) S^-2 = R S^-1
            vertices = np.broadcast_to(vertices, (batch,) + vertices.shape)
        else:
            model_normals = np.zeros((0, 3), np.float32)
            normal_maps = np.zeros((batch, 3, 3), np.float32)
        n = vertices.shape[1]
        translation = np.array([s.pose.translation for s in scenes], np.float32)
        z_avg = (camera.distance - translation[:, 2]).astype(np.float32)
        if camera.projection == "weak_perspective" and z_avg.min() <= 0:
            raise ValueError("a face lies behind the camera (Z_avg <= 0)")
        xy = np.empty((batch, n, 2), np.float32)
        depth = np.empty((batch, n), np.float32)
        world = np.empty((batch, n, 3), np.float32)
        texture_arr, colour_arr, use_texture = _kernel_albedo(self.albedo(n, colours, texture))
        colour_arr = np.broadcast_to(colour_arr, (batch,) + colour_arr.shape[-2:])
        lights = [LightingArrays.of(s.lighting) for s in scenes]
        n_lights = max(len(a.directions) for a in lights)
        ambient = np.stack([a.ambient for a in lights])
        directions = np.zeros((batch, n_lights, 3), np.float32)
        intensities = np.zeros((batch, n_lights, 3), np.float32)
        for b, a in enumerate(lights):
            directions[b, : len(a.directions)] = a.directions
            intensities[b, : len(a.directions)] = a.intensities
        ks = np.array([a.specular for a in lights], np.float32)
        shininess = np.array([a.shininess for a in lights], np.float32)
        sh = np.stack([a.sh for a in lights])
        use_sh = np.array([a.use_sh for a in lights])
        shadow_size = np.array([_shadow_size(a, camera) for a in lights], np.int64)
        normals = np.empty_like(world)
        out_h, out_w = camera.height // factor, camera.width // factor
        image = np.empty((batch, out_h, out_w, 3), np.float32)
        coverage = np.empty((batch, out_h, out_w), np.float32)
        depth_buf = np.empty((batch, camera.height, camera.width), np.float32)
        cx, cy = camera.center
        _render_batch_into(
            vertices,
            R,
            translation,
            z_avg,
            float(camera.focal),
            float(cx),
            float(cy),
            PROJECTION_CODES[camera.projection],
            self.triangles,
            self.occluders,
            self.corner_uv,
            self.cavity,
            texture_arr,
            colour_arr,
            use_texture,
            self.cull_back,
            np.float32(camera.distance),
            ambient,
            directions,
            intensities,
            ks,
            shininess,
            sh,
            use_sh,
            shadow_size,
            model_normals,
            normal_maps,
            xy,
            depth,
            world,
            normals,
            factor,
            image,
            coverage,
            depth_buf,
        )
        return (image, coverage, depth_buf) if with_depth else (image, coverage)

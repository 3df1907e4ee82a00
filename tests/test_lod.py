"""The coarse mesh for small images (render/lod.py): fewer triangles, the same texture."""

import numpy as np

from faceset.render import make_renderer
from faceset.render.lod import charts_of, cluster, texture_charts
from faceset.scene import Camera, Lighting, Scene

from .meshes import grid_plane


def _render(vertices, triangles, corner_uv, texture, size=64):
    camera = Camera(width=size, height=size, focal=100.0, distance=100.0, projection="orthographic")
    lighting = Lighting(ambient=(1, 1, 1), lights=(), specular=0)
    out = make_renderer(triangles, corner_uv).render(
        vertices, Scene(camera=camera, lighting=lighting), texture=texture
    )
    return out.image, out.raster.mask


def test_a_fine_plane_clusters_to_few_triangles_and_keeps_its_texture():
    vertices, triangles, uv = grid_plane(40.0, 81)  # 0.5 px spacing: most triangles sub-pixel
    corner_uv = uv[triangles]
    lod = cluster(vertices, triangles, corner_uv, cell=2.0)
    assert len(lod.triangles) < len(triangles) / 8
    v, u = np.mgrid[0:64, 0:64] / 63.0
    texture = np.stack([u, v, 0.5 + 0.5 * np.sin(6 * u)], -1).astype(np.float32)
    fine, mask = _render(vertices, triangles, corner_uv, texture)
    coarse, coarse_mask = _render(
        vertices[lod.representatives], lod.triangles, lod.corner_uv, texture
    )
    inner = mask & coarse_mask
    assert inner.sum() > 0.9 * mask.sum()
    assert np.abs(fine[inner] - coarse[inner]).mean() < 0.02
    # every coarse triangle keeps the fine mesh's orientation (facing +z: culling keeps it)
    p = vertices[lod.representatives][lod.triangles]
    normal_z = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2]
    assert (normal_z > 0).all()


def test_a_uv_seam_keeps_both_sides_textures():
    """Two halves of a plane on separate texture islands (u in [0, 0.4] and [0.6, 1]): the
    seam's vertices are shared, so the geometry stays joined, but each side keeps UVs of its
    own island."""
    vertices, triangles, uv = grid_plane(20.0, 21)
    corner_uv = uv[triangles].copy()
    centre_x = vertices[triangles].mean(axis=1)[:, 0]
    right = centre_x > 0
    corner_uv[~right, :, 0] *= 0.8  # left island u in [0, 0.4]
    corner_uv[right, :, 0] = 0.6 + (corner_uv[right, :, 0] - 0.5) * 0.8  # right: [0.6, 1]
    charts = texture_charts(triangles, corner_uv)
    assert len(set(charts[~right])) == 1 and len(set(charts[right])) == 1
    assert charts[~right][0] != charts[right][0]
    lod = cluster(vertices, triangles, corner_uv, cell=3.0)
    side = vertices[lod.representatives][lod.triangles].mean(axis=1)[:, 0] > 0
    assert lod.corner_uv[~side, :, 0].max() <= 0.4 + 1e-6
    assert lod.corner_uv[side, :, 0].min() >= 0.6 - 1e-6


def test_a_closed_mouth_opens_without_stretched_triangles():
    """Two sheets that touch at y = 0 when neutral (closed lips) and part under an expression
    (the lower one moves down by 8): clustered on the neutral shape alone, merged seam
    vertices stretch triangles across the opening; with the expression's deltas they do not."""
    upper_v, upper_t, upper_uv = grid_plane(20.0, 41)
    upper_v[:, 1] = upper_v[:, 1] / 2 + 5.0  # y in [0, 10]
    lower_v = upper_v.copy()
    lower_v[:, 1] -= 10.0  # y in [-10, 0]: the two sheets touch (do not share vertices)
    vertices = np.concatenate([upper_v, lower_v])
    triangles = np.concatenate([upper_t, upper_t + len(upper_v)])
    corner_uv = np.concatenate([upper_uv, upper_uv])[triangles]
    deltas = np.zeros((1,) + vertices.shape, np.float32)
    deltas[0, len(upper_v) :, 1] = -8.0
    opened = vertices + deltas[0]
    texture = np.ones((4, 4, 3), np.float32)

    def gap_coverage(v, t, uv):  # rendered pixels in the opening (0 > y > -8)
        _, mask = _render(v, t, uv, texture)
        return mask[33:39, 23:41].mean()  # y in (-1.5, -7.5), x in (-8.5, 9.5): 1 px a unit

    assert gap_coverage(opened, triangles, corner_uv) == 0.0
    naive = cluster(vertices, triangles, corner_uv, cell=3.0)
    aware = cluster(vertices, triangles, corner_uv, cell=3.0, deltas=deltas)
    assert gap_coverage(opened[naive.representatives], naive.triangles, naive.corner_uv) > 0.1
    assert gap_coverage(opened[aware.representatives], aware.triangles, aware.corner_uv) == 0.0
    assert len(aware.triangles) < len(triangles) / 4


def test_charts_are_kept_by_content_and_found_again_for_another_mesh():
    """charts_of: texture_charts of a mesh, found once for meshes of the same topology and UVs
    (new arrays with the same content), and found anew when the UVs differ."""
    vertices, triangles, uv = grid_plane(20.0, 21)
    corner_uv = uv[triangles].copy()
    first = charts_of(triangles, corner_uv)
    assert np.array_equal(first, texture_charts(triangles, corner_uv))
    assert charts_of(triangles.copy(), corner_uv.copy()) is first
    split = corner_uv.copy()
    right = vertices[triangles].mean(axis=1)[:, 0] > 0
    split[right, :, 0] += 2.0  # the right half on an island of its own
    charts = charts_of(triangles, split)
    assert np.array_equal(charts, texture_charts(triangles, split))
    assert len(set(first)) == 1 and len(set(charts)) == 2

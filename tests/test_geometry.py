import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from faceset.geometry import (
    angles_from_matrix,
    project,
    rotation_matrix,
    silhouette_vertices,
    vertex_normals,
    vertex_visibility,
    view,
)
from faceset.geometry.projection import frame, intrinsics
from faceset.render import rasterize
from faceset.scene import Camera, Pose

from .meshes import uv_sphere

NOSE = np.array([0.0, 0.0, 1.0])


def test_yaw_positive_turns_nose_to_image_left():
    nose = rotation_matrix(30, 0, 0) @ NOSE
    assert nose[0] == pytest.approx(-np.sin(np.radians(30)))
    assert nose[1] == pytest.approx(0)


def test_pitch_positive_looks_up():
    nose = rotation_matrix(0, 20, 0) @ NOSE
    assert nose[1] == pytest.approx(np.sin(np.radians(20)))


def test_roll_positive_is_counter_clockwise_in_the_image():
    camera = Camera(width=101, height=101, focal=1000, distance=100, projection="orthographic")
    right_ear = np.array([[5.0, 0.0, 0.0]])
    xy, _ = project(right_ear @ rotation_matrix(0, 0, 30).T, camera)
    # counter-clockwise on screen: a point right of centre moves up (smaller row)
    assert xy[0, 0] > 50 and xy[0, 1] < 50


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-170, 170),
    st.floats(-85, 85),
    st.floats(-170, 170),
)
def test_angles_round_trip(yaw, pitch, roll):
    got = angles_from_matrix(rotation_matrix(yaw, pitch, roll))
    assert got == pytest.approx((yaw, pitch, roll), abs=1e-6)


def test_rotation_is_orthonormal():
    R = rotation_matrix(12, -34, 56)
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1)


class TestProjection:
    camera = dict(width=101, height=81, focal=500.0, distance=50.0)
    point = np.array([[1.0, 2.0, 3.0]])

    def test_orthographic(self):
        xy, depth = project(self.point, Camera(**self.camera, projection="orthographic"))
        # scale f / D = 10 px/cm about the centre (50, 40), y down
        assert xy[0] == pytest.approx([60.0, 20.0])
        assert depth[0] == pytest.approx(47.0)

    def test_weak_perspective_uses_the_object_depth(self):
        cam = Camera(**self.camera, projection="weak_perspective")
        p = view(self.point, Pose(translation=(0, 0, 10)), cam)
        # Z_avg = D - t_z = 40, scale 12.5; the point is at (1, 2, 13)
        assert p.xy[0] == pytest.approx([62.5, 15.0])
        assert p.depth[0] == pytest.approx(37.0)

    def test_perspective(self):
        xy, depth = project(self.point, Camera(**self.camera, projection="perspective"))
        assert xy[0] == pytest.approx([50 + 500 / 47, 40 - 1000 / 47])

    def test_perspective_matches_opencv_intrinsics(self):
        cam = Camera(**self.camera, projection="perspective")
        K = intrinsics(cam)
        # OpenCV camera: x right, y down, z forward = our (x, -y, D - z)
        p_cv = np.array([1.0, -2.0, 47.0])
        uvw = K @ p_cv
        xy, _ = project(self.point, cam)
        assert xy[0] == pytest.approx(uvw[:2] / uvw[2])

    def test_pose_scale_and_translation(self):
        cam = Camera(**self.camera, projection="orthographic")
        p = view(self.point, Pose(scale=(2, 1, 1), translation=(1, 0, 0)), cam)
        assert p.world[0] == pytest.approx([3.0, 2.0, 3.0])

    def test_behind_the_camera_is_an_error(self):
        with pytest.raises(ValueError):
            project(np.array([[0, 0, 60.0]]), Camera(**self.camera, projection="perspective"))


def test_frame_centres_and_fills():
    vertices = np.array([[-5.0, -10.0, 0.0], [5.0, 10.0, 0.0], [3.0, 14.0, 2.0]])
    camera, shift = frame(vertices, 200, 100, fill=0.5)
    p = view(vertices, Pose(translation=shift), camera)
    assert (p.xy[:, 1].max() - p.xy[:, 1].min()) == pytest.approx(50.0, rel=1e-4)
    assert (p.xy[:, 0].min() + p.xy[:, 0].max()) / 2 == pytest.approx(camera.center[0])


def test_sphere_visibility_and_silhouette():
    vertices, triangles = uv_sphere(5.0, 32, 64)
    camera = Camera(width=128, height=128, focal=1000, distance=100, projection="orthographic")
    p = view(vertices, Pose(), camera)
    raster = rasterize(p.xy, p.depth, triangles, 128, 128)
    visible = vertex_visibility(p.xy, p.depth, raster.depth, tolerance=0.3)
    z = vertices[:, 2]
    assert visible[z > 1.0].all()
    assert not visible[z < -1.0].any()
    rim = silhouette_vertices(p.world, triangles, camera)
    assert len(rim) > 40
    assert np.abs(z[rim]).max() < 5.0 * np.sin(np.pi / 32) + 1e-4


def test_sphere_normals_are_radial():
    vertices, triangles = uv_sphere(3.0, 24, 48)
    normals = vertex_normals(vertices, triangles)
    radial = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", normals, radial).min() > 0.99


def test_rotation_matches_the_elementary_product():
    def rx(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    y, p, r = np.radians([25.0, -12.0, 40.0])
    assert np.allclose(rotation_matrix(25, -12, 40), rz(r) @ rx(-p) @ ry(-y))

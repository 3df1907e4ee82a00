import numpy as np
import pytest

from faceset.texture.mls import KINDS, mls_deform, mls_warp

RNG = np.random.default_rng(0)
P = RNG.random((12, 2)) * 100
Q = P + RNG.normal(0, 5, P.shape)


@pytest.mark.parametrize("kind", KINDS)
def test_handles_map_exactly(kind):
    assert np.abs(mls_deform(P, P, Q, kind) - Q).max() < 1e-3


@pytest.mark.parametrize("kind", KINDS)
def test_identity_when_handles_do_not_move(kind):
    v = RNG.random((500, 2)) * 120 - 10
    assert np.abs(mls_deform(v, P, P, kind) - v).max() < 1e-6


@pytest.mark.parametrize("kind", KINDS)
def test_the_map_is_smooth(kind):
    # on a fine grid the second differences vanish faster than the first (a C^2 map):
    # halving the step divides them by about 4 and 2
    def differences(h):
        s = 50 + np.arange(-5, 6) * h
        x, y = np.meshgrid(s, s)
        f = mls_deform(np.stack([x.ravel(), y.ravel()], 1), P, Q, kind).reshape(11, 11, 2)
        first = np.abs(f[1:] - f[:-1]).max()
        second = np.abs(f[2:] - 2 * f[1:-1] + f[:-2]).max()
        return first, second

    assert np.min(np.linalg.norm(P - 50, axis=1)) > 3  # the patch is away from the handles
    (f1, s1), (f2, s2) = differences(0.2), differences(0.1)
    assert f2 == pytest.approx(f1 / 2, rel=0.1)
    assert s2 == pytest.approx(s1 / 4, rel=0.2)


def test_global_transforms_are_reproduced():
    angle = np.radians(20)
    R = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    rotated = P @ R.T + 3
    v = RNG.random((50, 2)) * 100
    assert np.allclose(mls_deform(v, P, rotated, "rigid"), v @ R.T + 3, atol=1e-6)
    assert np.allclose(mls_deform(v, P, 2 * rotated, "similarity"), 2 * (v @ R.T + 3), atol=1e-6)
    shear = np.array([[1.0, 0.4], [0.0, 1.2]])
    assert np.allclose(mls_deform(v, P, P @ shear.T, "affine"), v @ shear.T, atol=1e-6)


def test_warp_moves_image_content_with_the_handles():
    image = np.zeros((64, 64), np.float32)
    image[30:34, 40:44] = 1.0  # a bright square at (41.5, 31.5)
    out_handles = np.array([[10.0, 10], [50, 10], [10, 50], [50, 50], [21.5, 31.5]])
    in_handles = out_handles.copy()
    in_handles[4] = [41.5, 31.5]  # the output point 4 shows the input square
    warped = mls_warp(image, out_handles, in_handles, (64, 64), "rigid")
    row, col = np.unravel_index(np.argmax(warped), warped.shape)
    assert abs(col - 21.5) <= 2 and abs(row - 31.5) <= 2

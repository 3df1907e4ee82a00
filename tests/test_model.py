import numpy as np
import pytest

from faceset.errors import ParameterError
from faceset.geometry import vertex_normals
from faceset.model.synthetic import synthetic_model


def test_instance_is_linear_in_the_coefficients(synthetic):
    m = synthetic
    assert np.allclose(m.shape(), m.mean)
    alpha = np.zeros(3, np.float32)
    alpha[2] = 1.5
    assert np.allclose(m.shape(alpha), m.mean + 1.5 * m.shape_basis[2], atol=1e-6)
    vertices, colours = m.instance(alpha, None, [0.0, 1.0])
    assert np.allclose(colours, np.clip(m.colour_mean + m.colour_basis[1], 0, 1), atol=1e-6)
    assert vertices.shape == (m.n_vertices, 3)


def test_expressions_by_name(synthetic):
    w = synthetic.expression_weights({"jawOpen": 1.0})
    moved = synthetic.shape(expression=w) - synthetic.mean
    chin = synthetic.landmarks[8]
    assert moved[chin, 1] < -0.5  # the chin drops
    with pytest.raises(ParameterError, match="no expression"):
        synthetic.expression_weights({"frown": 1})


def test_too_many_coefficients_is_an_error(synthetic):
    with pytest.raises(ParameterError):
        synthetic.shape(np.zeros(synthetic.n_shape_modes + 1))


def test_sample_is_standard_normal(synthetic):
    rng = np.random.default_rng(0)
    draws = np.array([synthetic.sample(rng)[0] for _ in range(400)])
    assert abs(draws.mean()) < 0.05 and draws.std() == pytest.approx(1.0, abs=0.05)
    alpha, beta = synthetic.sample(rng, shape_modes=7)
    assert len(alpha) == 7 and len(beta) == synthetic.n_colour_modes


def test_truncate_and_restrict(synthetic):
    t = synthetic.truncate(shape_modes=5, colour_modes=2)
    assert t.n_shape_modes == 5 and t.n_colour_modes == 2
    face = synthetic.restrict("face")
    assert face.n_vertices == len(synthetic.regions["face"])
    assert face.triangles.max() < face.n_vertices
    # landmarks keep pointing at the same positions
    assert np.allclose(face.mean[face.landmarks], synthetic.mean[synthetic.landmarks])
    with pytest.raises(ParameterError, match="no region"):
        synthetic.restrict("tail")


def test_modes_have_decreasing_variance(synthetic):
    rms = np.sqrt((synthetic.shape_basis**2).sum(axis=2).mean(axis=1))
    assert np.all(np.diff(rms) < 0)
    flat = synthetic.shape_basis.reshape(synthetic.n_shape_modes, -1)
    gram = flat @ flat.T
    assert np.abs(gram - np.diag(np.diag(gram))).max() < 1e-3 * gram.max()


def test_the_synthetic_model_is_the_same_whatever_the_blas_threads():
    """Its modes come from an SVD, whose signs (and, beyond the fields' span, directions) are
    arbitrary: they are fixed so that the model does not depend on the BLAS thread count
    (with the sign taken from each mode's sum, zero up to rounding, 2 threads flipped modes
    and zeroed one)."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    bases = []
    for threads in (1, 2):
        with threadpoolctl.threadpool_limits(threads):
            bases.append(synthetic_model().shape_basis)
    assert np.allclose(bases[0], bases[1], atol=1e-5)
    with pytest.raises(ValueError, match="span 24 modes"):
        synthetic_model(shape_modes=25)


def test_synthetic_landmarks_are_anatomical(synthetic):
    lm = synthetic.mean[synthetic.landmarks]
    assert len(set(synthetic.landmarks.tolist())) == 68
    # iBUG point 0 is on the subject's right (-x), 16 on the left
    assert lm[0, 0] < -5 and lm[16, 0] > 5
    for right, left in ((0, 16), (36, 45), (39, 42), (48, 54), (17, 26), (31, 35)):
        assert lm[right, 0] == pytest.approx(-lm[left, 0], abs=0.4)
        assert lm[right, 1] == pytest.approx(lm[left, 1], abs=0.4)
    assert np.argmax(lm[:, 2]) == 30  # the nose tip is the most forward point
    eyes, nose, mouth, chin = lm[36:48, 1].mean(), lm[30, 1], lm[48:68, 1].mean(), lm[8, 1]
    assert eyes > nose > mouth > chin


def test_synthetic_normals_point_outward(synthetic):
    normals = vertex_normals(synthetic.mean, synthetic.triangles)
    outward = np.einsum("ij,ij->i", normals, synthetic.mean - synthetic.mean.mean(axis=0))
    assert (outward > 0).mean() > 0.97


def test_synthetic_uv_seam_uses_corners(synthetic):
    uv = synthetic.corner_uv
    assert uv.shape == (len(synthetic.triangles), 3, 2)
    # no triangle stretches across the whole texture (the seam is split per corner)
    assert np.ptp(uv[..., 0], axis=1).max() < 0.1


def test_ict_regions_and_narrow_face(ict):
    assert ict.n_vertices == 26719 and ict.n_shape_modes == 100 and ict.n_expressions == 53
    narrow = ict.narrow_face()
    assert narrow.n_vertices == 6706
    face = ict.restrict("face")
    assert face.landmarks is not None
    lm = ict.mean[ict.landmarks]
    assert lm[0, 0] < 0 < lm[16, 0]
    assert np.argmax(lm[:, 2]) == 30


def test_ict_default_colours_paint_the_eyes(ict):
    colours = ict.default_colours()
    eyeball = ict.regions["eyeball_left"]
    assert colours[eyeball].mean() > colours[ict.regions["face"]].mean() - 0.3
    assert colours[eyeball].min() < 0.3  # the iris
    surfaces = ict.surfaces()
    assert not any(r.startswith("lacrimal") for r in surfaces.regions)

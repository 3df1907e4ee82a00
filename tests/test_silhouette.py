"""The silhouette term (fitting/silhouette.py): the outline below the eyes fitted to a head
region, on the synthetic model rendered with known shapes at known poses."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from faceset import reconstruct as rc
from faceset.fitting import silhouette as sil
from faceset.fitting.landmarks import ContourMatcher
from faceset.fitting.linear_shape import LineTargets, fit_shape_to_landmarks
from faceset.fitting.pipeline import FitOptions, Fitter
from faceset.geometry.projection import view
from faceset.image.observation import Observation
from faceset.render import make_renderer
from faceset.scene import Camera, Pose, Scene
from faceset.texture.hair import skin_distance

# a head wide at the cheeks and narrow at the jaw (and the reverse): the synthetic model's
# modes 0, 2 and 4 move its outline most
TRUTHS = [(2.5, 0.0, -2.0, 0.0, 2.0), (-2.5, 0.0, 0.0, 0.0, -2.0)]


class Case:
    """A synthetic head of known shape at a known pose: its photo, landmarks and region."""

    def __init__(self, model, truth, yaw, field=30.0):
        self.model = model
        self.alpha = np.zeros(model.n_shape_modes, np.float32)
        self.alpha[: len(truth)] = truth
        self.vertices = model.shape(self.alpha)
        camera = Camera(width=256, height=256, focal=256 * 100 / field, distance=100)  # cm across
        self.scene = Scene(pose=Pose(yaw=yaw), camera=camera)
        image = (
            make_renderer(model.triangles)
            .render(
                self.vertices,
                self.scene,
                colours=model.colour(),
                supersample=2,
                background=(0.5, 0.5, 0.5),
            )
            .image
        )
        self.photo = (image * 255).round().astype(np.uint8)
        self.face = np.sort(model.regions["face"])
        self.matcher = ContourMatcher(model.restrict("face"))
        fixed = view(self.vertices[model.landmarks], self.scene.pose, camera).xy
        corr = self.matcher.correspondence(self.vertices[self.face], self.scene.pose, camera, fixed)
        self.landmarks = view(self.vertices[self.face][corr.vertices], self.scene.pose, camera).xy
        self.outline = sil.OutlineModel(model)
        self.region = self.mask(self.vertices)
        self.expressions = np.arange(model.n_expressions)

    def mask(self, vertices):
        return self.outline.outline(vertices, self.scene.pose, self.scene.camera)[3]

    def landmark_fit(self):
        """The landmarks-only solve at the known pose (the jaw points re-picked)."""
        m, pose, camera = self.model, self.scene.pose, self.scene.camera
        alpha, weights = np.zeros(m.n_shape_modes, np.float32), np.zeros(m.n_expressions)
        for _ in range(3):
            shape = m.shape(alpha, weights)[self.face]
            corr = self.matcher.correspondence(shape, pose, camera, self.landmarks)
            alpha, weights = fit_shape_to_landmarks(
                m,
                self.face[corr.vertices],
                corr.weights,
                self.landmarks,
                pose,
                camera,
                m.n_shape_modes,
                self.expressions,
            )
        return alpha, weights

    def silhouette_fit(self, alpha, weights, region):
        return sil.fit_silhouette(
            self.model,
            self.outline,
            self.matcher,
            self.face,
            self.landmarks,
            self.scene.pose,
            self.scene.camera,
            alpha,
            weights,
            region,
            self.photo,
            skin_distance,
        )

    def offsets(self, alpha, weights, region):
        """Signed distances (px, + outside) of the outline's points from ``region``'s edge."""
        _, points, _, _ = self.outline.outline(
            self.model.shape(alpha, weights), self.scene.pose, self.scene.camera
        )
        return sil._sample(sil.signed_distance(region), points)


@pytest.mark.parametrize("truth", TRUTHS)
@pytest.mark.parametrize("yaw", [0.0, 20.0])
def test_outline_moves_to_the_true_one(synthetic, truth, yaw):
    case = Case(synthetic, truth, yaw)
    alpha0, weights0 = case.landmark_fit()
    fitted = case.silhouette_fit(alpha0, weights0, case.region)
    before = np.abs(case.offsets(alpha0, weights0, case.region)).mean()
    after = np.abs(case.offsets(fitted.alpha, fitted.weights, case.region)).mean()
    # measured (the inner face held, HOLD_WEIGHT 300): 0.93-1.43 px -> 0.43-0.61 px on the
    # machine the term was written on; 0.64-1.04 -> 0.40-0.59 px on another (2026-12-16: the
    # landmark fit alone lands nearer there, the silhouette's fit about as near)
    assert before > 0.6
    assert after < 0.8 * before and after < 0.65
    error0 = np.linalg.norm(alpha0 - case.alpha)
    error1 = np.linalg.norm(fitted.alpha - case.alpha)
    # the outline does not fix every mode the landmarks leave open: measured 0.44-1.16 ->
    # 0.37-0.90, and on the other machine 0.43-0.49 -> 0.32-0.48 (0.72-1.11 of it)
    assert error1 < 1.2 * error0
    assert fitted.matched >= 30
    assert fitted.distance_after < fitted.distance_before


def test_a_narrower_region_pulls_the_cheeks_in(synthetic):
    case = Case(synthetic, TRUTHS[0], 20.0)
    alpha0, weights0 = case.landmark_fit()
    own = case.mask(synthetic.shape(alpha0, weights0))
    narrow = cv2.erode(own.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)  # 4 px in
    fitted = case.silhouette_fit(alpha0, weights0, narrow)
    before = case.offsets(alpha0, weights0, narrow).mean()
    assert before > 3.0  # the outline lies outside (measured 5.3 px)
    assert case.offsets(fitted.alpha, fitted.weights, narrow).mean() < before / 2  # 2.0 px
    # the cheeks (image width of the head between the mouth and the eyes) are narrower
    rows = slice(int(case.landmarks[36:48, 1].mean()), int(case.landmarks[48:68, 1].mean()))

    def width(mask):
        return mask[rows].sum(axis=1).mean()

    assert width(case.mask(synthetic.shape(fitted.alpha, fitted.weights))) < width(own) - 4


def test_its_own_silhouette_moves_nothing(synthetic):
    case = Case(synthetic, TRUTHS[1], -20.0)
    alpha0, weights0 = case.landmark_fit()
    own = case.mask(synthetic.shape(alpha0, weights0))
    fitted = case.silhouette_fit(alpha0, weights0, own)
    assert fitted.distance_before < 0.01
    assert np.abs(fitted.alpha - alpha0).max() < 0.1


def test_line_targets_act_along_their_normal_only(synthetic):
    case = Case(synthetic, TRUTHS[0], 10.0)
    m, pose, camera = synthetic, case.scene.pose, case.scene.camera
    corr = case.matcher.correspondence(m.shape()[case.face], pose, camera, case.landmarks)
    args = (
        m,
        case.face[corr.vertices],
        corr.weights,
        case.landmarks,
        pose,
        camera,
        m.n_shape_modes,
        case.expressions,
    )
    base = fit_shape_to_landmarks(*args)
    vertex, points, normals, _ = case.outline.outline(m.shape(*base), pose, camera)
    tangent = np.stack([-normals[:, 1], normals[:, 0]], 1)
    weights = np.full(len(vertex), 1.0)
    slid = fit_shape_to_landmarks(
        *args, LineTargets(vertex, points + 5 * tangent, normals, weights)
    )
    pushed = fit_shape_to_landmarks(
        *args, LineTargets(vertex, points + 2 * normals, normals, weights)
    )
    # targets slid along the outline ask nothing of it; outward targets widen the head
    assert np.abs(slid[0] - base[0]).max() < 0.02
    assert np.abs(pushed[0] - base[0]).max() > 0.2
    widened = view(m.shape(*pushed)[vertex], pose, camera).xy - points
    assert np.einsum("mc,mc->m", widened, normals).mean() > 0.5


def test_the_fit_runs_it_when_switched_on(synthetic):
    # 40 cm across the frame: the room shows beyond the head's far band, so the segmentation
    # has certain background to contrast with (texture/segment.py; at 30 cm the band reaches
    # every corner and the region is the whole photo, which leaves the outline nothing to meet)
    case = Case(synthetic, TRUTHS[0], 15.0, field=40.0)
    observed = Observation.given(case.photo, case.landmarks)
    on = rc.fitter(synthetic, FitOptions(optimizer="lm", silhouette=True)).fit(observed)
    off = Fitter(synthetic, FitOptions(optimizer="lm")).fit(observed)  # default
    assert [s.name for s in off.stages][:3] == ["start", "rigid", "colour"]
    stage = next(s for s in on.stages if s.name == "silhouette")
    assert stage.detail["matched"] > 0
    rigid_alpha = next(s for s in on.stages if s.name == "rigid").scene.coefficients.shape
    # off: the landmark solution is the fit's; on: the shape moved, and the vertices the
    # fit hands on are those of the final coefficients
    assert np.allclose(off.scene.coefficients.shape, rigid_alpha)
    assert np.abs(np.asarray(on.scene.coefficients.shape) - rigid_alpha).max() > 0.05
    assert np.allclose(
        on.vertices,
        synthetic.shape(on.scene.coefficients.shape, on.scene.coefficients.expression),
        atol=1e-4,
    )
    assert on.pose == off.pose


def test_the_inner_face_is_held(synthetic):
    case = Case(synthetic, TRUTHS[0], 20.0)
    alpha0, weights0 = case.landmark_fit()
    own = case.mask(synthetic.shape(alpha0, weights0))
    narrow = cv2.erode(own.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    start = synthetic.shape(alpha0, weights0)[case.outline.interior]

    def moved(hold):
        fitted = sil.fit_silhouette(
            synthetic,
            case.outline,
            case.matcher,
            case.face,
            case.landmarks,
            case.scene.pose,
            case.scene.camera,
            alpha0,
            weights0,
            narrow,
            case.photo,
            skin_distance,
            hold=hold,
        )
        inner = synthetic.shape(fitted.alpha, fitted.weights)[case.outline.interior]
        return np.linalg.norm(inner - start, axis=1).mean()

    free, held = moved(0.0), moved(sil.HOLD_WEIGHT)
    print(f"inner face moved {free:.3f} cm free, {held:.3f} cm held")
    assert held < 0.5 * free

"""The staged fit of a morphable model to one photo (sec 5.2.3).

1. Face and landmarks: an :class:`~faceset.image.observation.Observation` of the photo
   (reconstruct/observe.py: detection with fallbacks and a landmarker's 68 points, or the
   user's file). Its markup picks the correspondence: iBUG's jaw points slide on the
   silhouette; a surface markup's (MediaPipe's face mesh) are the fixed vertices the model's
   data file lists. The fitted expressions are those the data file names.
2. Stage I, rigid + colour: closed-form affine pose, refined on E_marks by DE and/or LM with
   the jaw points sliding on the silhouette, alternating with the linear shape-from-landmarks
   solve; then the six HSI colour parameters on E_I (sec 5.1.3).
3. Stage II, light: Phong ambient and directional intensities, direction, K_s and n on E_I,
   from a closed-form Lambertian start; then, at the rigid pose, the outline below the eyes
   fitted to the photo's head region (silhouette.py: GrabCut seeded by the landmark fit, the
   outline's ICP targets joining the linear solve, the inner face held).
4. Stage III, shape: DE over the first K shape modes and the expression weights (Gaussian
   population, sec 5.2.1, centred on the landmark solution) on E_I + landmark term + prior;
   then the colour coefficients beta where the model has a colour basis.
5. Where the photo's light is known (``light_direction``, ``ambient_share``): Stage II's
   search again at the final geometry with the known part kept (appearance.KnownLight); the
   fit's light, which the texture is de-lit by.

The photometric stages work on the face crop at a working resolution, diffused first
(sec 5.1.4). Each stage keeps a record (cost, time, learning curve, scene) for
``learning_curve.png`` and ``stages.png``. Optimizers: ``lm`` is the fast path (closed form
and LM for pose and light, the linear shape; no DE); ``de`` runs Differential Evolution in
every stage; ``de+lm`` does too and polishes stages I and II by LM.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..geometry.projection import default_focal, view
from ..image.landmarks import inter_ocular
from ..image.observation import Observation
from ..image.preprocess import DEFAULT_ITERATIONS
from ..image.registry import check_detector, check_landmarker
from ..model.morphable import MorphableModel, evaluate_shape
from ..scene import Camera, Coefficients, ColourTransform, Lighting, Pose, Scene
from . import appearance as ap
from .landmarks import (
    ContourMatcher,
    Correspondence,
    FixedMarkup,
    landmark_residuals,
    nme,
)
from .linear_shape import LANDMARK_NOISE, fit_shape_to_landmarks
from .optimize import DESettings, differential_evolution, levenberg_marquardt
from .result import FitResult, StageRecord
from .rigid import affine_start, refine_pose
from .silhouette import OutlineModel, Segmentation, fit_silhouette

__all__ = ["FitOptions", "FitResult", "Fitter", "OPTIMIZERS", "Progress", "StageRecord"]

OPTIMIZERS = ("lm", "de", "de+lm")
LANDMARK_WEIGHT = 0.05  # weight of the landmark term (in units of its noise) beside E_I
PRIOR_WEIGHT = 0.01  # weight of |alpha|^2 / K beside E_I
POOR_FIT_NME = 0.12  # above this landmark NME the fit is flagged as poor
# The shape population is Gaussian (sec 5.2.1) but centred on the landmark solution with this
# spread, not N(0, 1): in 70+ dimensions a prior-wide population never improves on the seed
# within a few dozen generations (its learning curve stays flat), a local one does.
SHAPE_SPREAD = 0.3
Progress = Callable[[str, int, float], None]


@dataclass(frozen=True)
class FitOptions:
    """Everything that steers a reconstruction (the command line's options): ``detector``,
    ``landmarker``, ``face_index`` and ``face_box`` steer the observation
    (reconstruct/observe.py), the rest the fit."""

    detector: str = "hog"
    landmarker: str = "dlib"
    face_index: int | None = None
    face_box: str | tuple[float, float, float, float] | None = None
    diffusion: int = DEFAULT_ITERATIONS
    optimizer: str = "de+lm"
    projection: str = "weak_perspective"
    focal: float | None = None
    shape_modes: int = 70
    population: int = 50
    generations: int = 40
    f: float = 0.8
    cr: float = 0.5
    strategy: str = "rand/1"
    time_budget: float | None = None
    contour_iterations: int = 12
    silhouette: bool = False  # fit the outline below the eyes to the photo's head region
    # the photo's light where it is known (appearance.KnownLight): its lamp's (azimuth,
    # elevation) in degrees and / or the ambient share of its intensity; Stage II fits the rest
    light_direction: tuple[float, float] | None = None
    ambient_share: float | None = None
    work_size: int = ap.WORK_SIZE
    seed: int = 0

    def __post_init__(self):
        check_detector(self.detector)
        check_landmarker(self.landmarker)
        if self.optimizer not in OPTIMIZERS:
            raise ParameterError(f"--optimizer must be one of {', '.join(OPTIMIZERS)}")
        if self.shape_modes < 0:
            raise ParameterError(f"--modes must be >= 0, got {self.shape_modes}")
        if self.focal is not None and self.focal <= 0:
            raise ParameterError(f"--focal must be positive, got {self.focal}")
        if self.time_budget is not None and self.time_budget <= 0:
            raise ParameterError(f"--time-budget must be positive, got {self.time_budget}")
        if not 32 <= self.work_size <= 512:
            raise ParameterError(f"the working size must be in [32, 512], got {self.work_size}")
        if self.light_direction is not None:
            bad = ParameterError(
                "the light direction must be an azimuth in [-180, 180] and an elevation in "
                f"[-90, 90] (degrees), got {self.light_direction!r}"
            )
            try:
                azimuth, elevation = (float(a) for a in self.light_direction)
            except (TypeError, ValueError):
                raise bad from None
            if not (-180.0 <= azimuth <= 180.0 and -90.0 <= elevation <= 90.0):
                raise bad
            object.__setattr__(self, "light_direction", (azimuth, elevation))
        if self.ambient_share is not None:
            try:
                share = float(self.ambient_share)
            except (TypeError, ValueError):
                share = float("nan")
            if not 0.0 <= share < 1.0:
                got = self.ambient_share
                raise ParameterError(f"the ambient share must be in [0, 1), got {got!r}")
            object.__setattr__(self, "ambient_share", share)
        if self.contour_iterations < 1:
            raise ParameterError("at least one rigid iteration is needed")
        DESettings(
            population=self.population,
            f=self.f,
            cr=self.cr,
            strategy=self.strategy,
            generations=self.generations,
        )  # (validates the DE settings)

    @property
    def uses_de(self) -> bool:
        return "de" in self.optimizer

    @property
    def uses_lm(self) -> bool:
        return "lm" in self.optimizer

    @property
    def known_light(self) -> ap.KnownLight:
        return ap.KnownLight(self.light_direction, self.ambient_share)


@dataclass
class _State:
    """What the stages hand on to each other."""

    camera: Camera
    pose: Pose
    alpha: np.ndarray
    weights: np.ndarray
    vertices: np.ndarray
    corr: Correspondence
    colour: np.ndarray = field(default_factory=lambda: ColourTransform().as_vector())
    lighting: Lighting = field(default_factory=Lighting)
    beta: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))

    def scene(self, camera: Camera | None = None) -> Scene:
        return Scene(
            pose=self.pose,
            camera=camera or self.camera,
            lighting=self.lighting,
            coefficients=Coefficients(shape=self.alpha, expression=self.weights, colour=self.beta),
            colour_transform=ColourTransform.from_vector(self.colour),
        )


class _Clock:
    """Splits an optional total time budget over the DE stages."""

    SHARES = {"rigid": 0.1, "colour": 0.1, "light": 0.2, "shape": 0.5, "albedo": 0.1}

    def __init__(self, budget: float | None):
        self.budget = budget

    def settings(self, options: FitOptions, stage: str) -> DESettings:
        return DESettings(
            population=options.population,
            f=options.f,
            cr=options.cr,
            strategy=options.strategy,
            generations=options.generations,
            time_budget=None if self.budget is None else self.budget * self.SHARES[stage],
        )


def _reporter(progress: Progress | None, name: str):
    if progress is None:
        return None
    return lambda generation, best, x: progress(name, generation, best)


class Fitter:
    """A model prepared for fitting (the face region, truncated modes, contour candidates);
    fit many photos with one."""

    def __init__(
        self,
        model: MorphableModel,
        options: FitOptions = FitOptions(),
        segmentation: Segmentation | None = None,
    ):
        """``segmentation`` reads the photo's head region for the silhouette stage
        (``options.silhouette``; fitting/silhouette.py)."""
        if model.landmarks is None:
            raise ParameterError(f"model {model.name} has no 68-point landmarks to fit with")
        self.model = model
        self.options = options
        region = model.restrict("face") if "face" in model.regions else model
        if region.landmarks is None:
            region = model
        self.face_indices = (
            np.sort(model.regions["face"]) if region is not model else np.arange(model.n_vertices)
        )
        self.fit_model = region.truncate(shape_modes=min(options.shape_modes, model.n_shape_modes))
        self.k_modes = self.fit_model.n_shape_modes
        self.segmentation = segmentation
        self.expressions = model.data.expression_indices(
            self.fit_model.expression_names, model.data.fitted_expressions
        )
        self.matcher = ContourMatcher(self.fit_model)
        # surface markups (MediaPipe's points): fixed vertices, found in the fit model's
        # indices on first use
        self.face_indices_in_region = region is not model
        self.surface_markups: dict[str, FixedMarkup] = {}
        self.base_colours = self.fit_model.colour()
        self.outline = None  # the silhouette term's model and outline, made on first use
        lm = model.mean[model.landmarks]
        self.model_iod = float(np.linalg.norm(lm[36] - lm[45]))
        self.batch = None

    # --- the whole fit ---------------------------------------------------------------
    def fit(
        self,
        observation: Observation,
        initial: Scene | None = None,
        progress: Progress | None = None,
    ) -> FitResult:
        """Fit the model to an observed photo (its landmarks, reconstruct/observe.py).

        The rigid stage starts from the closed-form affine pose and the mean face, or, with
        ``initial``, from that scene's camera, pose, shape and expression coefficients,
        colour transform and light (a scene at the photo's resolution, e.g. an earlier fit's).
        """
        started = time.perf_counter()
        options = self.options
        rgb, landmarks, box = observation.photo, observation.landmarks, observation.box
        height, width = rgb.shape[:2]
        messages: list[str] = list(observation.messages)
        rng = np.random.default_rng(options.seed)
        clock = _Clock(options.time_budget)
        matcher = self._markup(observation.markup)

        if initial is None:
            focal = options.focal or default_focal(width, height)
            camera = Camera(
                width=width,
                height=height,
                focal=focal,
                distance=focal * self.model_iod / max(inter_ocular(landmarks), 1.0),
                projection=options.projection,
            )
        else:
            camera = initial.camera
            if (camera.width, camera.height) != (width, height):
                raise ParameterError(
                    f"the initial scene's camera is {camera.width}x{camera.height}, the photo "
                    f"{width}x{height}"
                )
        state, start_scene, rigid = self._rigid(
            landmarks, camera, rng, clock, progress, matcher, initial
        )
        rigid.detail["detection_seconds"] = observation.seconds
        stages = [StageRecord("start", float("nan"), 0.0, 0, [], start_scene), rigid]
        work = ap.working_view(rgb, camera, landmarks, box, options.work_size, options.diffusion)
        # colour and light change no geometry: both shade one G-buffer of the rigid fit
        g = ap.gbuffer(self.fit_model, state.vertices, state.scene(work.camera), work)
        stages.append(self._colour(state, g, rng, clock, progress))
        stages.append(self._light(state, g, rng, clock, progress))
        if options.silhouette:
            # after the light, which the landmark fit's inner face determines (the outline
            # keeps it in place): the light fit is that fragile that any change of geometry
            # can turn its direction, and the light is no business of the outline
            stages.append(self._silhouette(state, rgb, landmarks, matcher))
        if options.uses_de:
            stages.append(self._shape(state, work, rng, clock, progress))
            if self.fit_model.n_colour_modes:
                stages.append(self._albedo(state, work, rng, clock, progress))
        if options.known_light != ap.KnownLight():
            # the photo's own light, where it is known, at the final geometry: the albedo is
            # the photo divided by its shading. The stages before fit the light freely: with
            # the known light a model without an albedo basis explains the skin's own
            # brightness (brows, beard, a darker jaw) by its shape (KnownLight)
            g = ap.gbuffer(self.fit_model, state.vertices, state.scene(work.camera), work)
            stages.append(
                self._light(state, g, rng, clock, progress, options.known_light, "known light")
            )

        corr = matcher.correspondence(state.vertices, state.pose, camera, landmarks)
        reprojected = view(state.vertices[corr.vertices], state.pose, camera).xy.astype(float)
        error = nme(reprojected, landmarks)
        if error > POOR_FIT_NME:
            messages.append(
                f"the model fits the landmarks poorly (NME {error:.3f} > {POOR_FIT_NME}); "
                "check overlay.png and correct the landmarks with --landmarks"
            )
        return FitResult(
            model_name=self.model.name,
            image_size=(width, height),
            face_box=box,
            landmarks=landmarks,
            landmarks_source=observation.source,
            scene=state.scene(),
            vertices=self.model.shape(state.alpha, state.weights),
            reprojected=reprojected,
            landmark_vertices=self.face_indices[corr.vertices],
            nme=error,
            stages=stages,
            messages=messages,
            seconds=observation.seconds + time.perf_counter() - started,
        )

    def _markup(self, markup: str):
        """The correspondence of a markup: the sliding iBUG jaw, or a surface markup's
        fixed vertices (the model's data file; its iBUG vertices, fixed, without a table)."""
        if markup == "ibug":
            return self.matcher
        if markup not in self.surface_markups:
            vertices = self.model.data.landmark_vertices(markup, self.model.n_vertices)
            if vertices is not None and self.face_indices_in_region:
                local = np.searchsorted(self.face_indices, vertices)
                ok = np.all(local < len(self.face_indices))
                vertices = local if ok and np.all(self.face_indices[local] == vertices) else None
            self.surface_markups[markup] = FixedMarkup(
                self.matcher.fixed if vertices is None else vertices
            )
        return self.surface_markups[markup]

    # --- stage I: rigid registration and landmark shape -------------------------------
    def _rigid(self, landmarks, camera, rng, clock, progress, matcher, initial=None):
        t0 = time.perf_counter()
        options, m = self.options, self.fit_model
        alpha = np.zeros(self.k_modes, np.float32)
        weights = np.zeros(m.n_expressions, np.float32)
        if initial is None:
            vertices = m.shape()
            interior = np.arange(17, 68)
            pose = affine_start(vertices[matcher.fixed[interior]], landmarks[interior], camera)
            start_scene = Scene(pose=pose, camera=camera)
        else:
            given = initial.coefficients
            shape = np.asarray(given.shape, np.float32)[: self.k_modes]
            alpha[: len(shape)] = shape
            expression = np.asarray(given.expression, np.float32)
            if len(expression) > m.n_expressions:
                raise ParameterError(
                    f"the initial scene has {len(expression)} expression weights, the model "
                    f"{m.n_expressions}"
                )
            weights[: len(expression)] = expression
            vertices = m.shape(alpha, weights)
            pose = initial.pose
            start_scene = Scene(
                pose=pose,
                camera=camera,
                coefficients=Coefficients(shape=alpha, expression=weights),
            )
        curve: list[float] = []
        evaluations = 0
        cost = float("nan")
        for iteration in range(options.contour_iterations):
            corr = matcher.correspondence(vertices, pose, camera, landmarks)
            before = np.array([pose.yaw, pose.pitch, pose.roll])
            method = options.optimizer if iteration == 0 else "lm"
            pose, result = refine_pose(
                vertices[corr.vertices],
                landmarks,
                corr.weights,
                pose,
                camera,
                method,
                clock.settings(options, "rigid"),
                rng,
                self.model_iod * 3,
            )
            curve += result.curve
            evaluations += result.evaluations
            cost = result.cost
            alpha, weights = fit_shape_to_landmarks(
                m,
                corr.vertices,
                corr.weights,
                landmarks,
                pose,
                camera,
                self.k_modes,
                self.expressions,
            )
            vertices = m.shape(alpha, weights)
            if progress:
                progress("rigid", iteration + 1, cost)
            if (
                iteration
                and np.abs(np.array([pose.yaw, pose.pitch, pose.roll]) - before).max() < 0.05
            ):
                break  # pose, shape and sliding jaw points have settled
        corr = matcher.correspondence(vertices, pose, camera, landmarks)
        state = _State(
            camera=camera, pose=pose, alpha=alpha, weights=weights, vertices=vertices, corr=corr
        )
        if initial is not None:
            state.colour = initial.colour_transform.as_vector()
            state.lighting = initial.lighting
        record = StageRecord(
            "rigid", cost, time.perf_counter() - t0, evaluations, curve, state.scene()
        )
        return state, start_scene, record

    # --- stage I, after the pose: the outline fitted to the photo's head region ----------
    def _silhouette(self, state: _State, rgb, landmarks, matcher) -> StageRecord:
        if self.segmentation is None:
            raise ParameterError(
                "the silhouette stage needs the photo's segmentation: fit through "
                "faceset.reconstruct (which hands in the texture package's)"
            )
        t0 = time.perf_counter()
        if self.outline is None:
            truncated = self.model.truncate(shape_modes=self.k_modes)
            self.outline = truncated, OutlineModel(truncated)
        full, outline = self.outline
        # segmented once, seeded by the landmark fit's silhouette (never by the outline being
        # fitted): the rounds below move the outline toward a fixed region
        vertices = full.shape(state.alpha, state.weights)
        _, _, _, mask = outline.outline(vertices, state.pose, state.camera)
        region = self.segmentation.head_region(rgb, landmarks, mask)
        result = fit_silhouette(
            full,
            outline,
            matcher,
            self.face_indices,
            landmarks,
            state.pose,
            state.camera,
            state.alpha,
            state.weights,
            region,
            rgb,
            self.segmentation.skin_distance,
        )
        state.alpha, state.weights = result.alpha, result.weights
        state.vertices = self.fit_model.shape(state.alpha, state.weights)
        state.corr = matcher.correspondence(state.vertices, state.pose, state.camera, landmarks)
        # the outline's mean distance from the region's edge (inter-ocular distances; None
        # where no point matched)
        before, after = (
            None if np.isnan(d) else d for d in (result.distance_before, result.distance_after)
        )
        detail = {
            "rounds": result.rounds,
            "matched": result.matched,
            "outline_distance_before": before,
            "outline_distance_after": after,
        }
        cost = float("nan") if after is None else after
        return StageRecord(
            "silhouette", cost, time.perf_counter() - t0, result.rounds, [], state.scene(), detail
        )

    # --- stage I, second half: the HSI colour transform -------------------------------
    def _colour(self, state: _State, g: ap.GBuffer, rng, clock, progress) -> StageRecord:
        t0 = time.perf_counter()
        cost = ap.ColourCost(g, self.base_colours, state.lighting)
        x0 = state.colour
        curve, evaluations = [], 0
        if self.options.uses_de:
            lower, upper = ap.colour_bounds()
            result = differential_evolution(
                cost,
                lower,
                upper,
                clock.settings(self.options, "colour"),
                rng=rng,
                centre=x0,
                spread=np.array([10.0, 0.1, 0.1, 0.2, 0.1, 0.2]),
                seed_members=x0[None],
                callback=_reporter(progress, "colour"),
            )
            x0, curve, evaluations = result.x, result.curve, result.evaluations
        state.colour = x0
        return StageRecord(
            "colour",
            float(cost(x0[None])[0]),
            time.perf_counter() - t0,
            evaluations,
            curve,
            state.scene(),
        )

    # --- stage II: light ----------------------------------------------------------------
    def _light(
        self,
        state: _State,
        g: ap.GBuffer,
        rng,
        clock,
        progress,
        known: ap.KnownLight | None = None,
        name: str = "light",
    ) -> StageRecord:
        """Stage II's light at the geometry of ``g``: free, or its ``known`` part kept."""
        t0 = time.perf_counter()
        colours = ap.transformed_colours(self.base_colours, state.colour)
        known = known or ap.KnownLight()
        lower, upper = known.bounds()
        start = ap.linear_light(g, colours, known)
        x0 = np.clip(known.free(ap.lighting_to_vector(start)), lower, upper)
        cost = ap.LightCost(g, colours, known)

        curve, evaluations = [float(cost(x0[None])[0])], 1
        if self.options.uses_de:
            result = differential_evolution(
                cost,
                lower,
                upper,
                clock.settings(self.options, "light"),
                rng=rng,
                centre=x0,
                spread=(upper - lower) / 8,
                seed_members=x0[None],
                callback=_reporter(progress, name),
            )
            x0, curve, evaluations = (
                result.x,
                curve + result.curve,
                evaluations + result.evaluations,
            )
        if self.options.uses_lm:
            # each LM step costs a 10-column finite-difference Jacobian; the fast path polishes
            # on every 4th pixel and for a few steps (worth its cost in texture PSNR)
            fast = not self.options.uses_de
            lm_cost = ap.LightCost(g.every(4), colours, known) if fast else cost
            polished = levenberg_marquardt(
                lm_cost.residuals, x0, lower, upper, max_evaluations=8 if fast else 60
            )
            evaluations += polished.evaluations
            if cost(polished.x[None])[0] <= cost(x0[None])[0]:
                x0 = polished.x
                curve.append(float(cost(x0[None])[0]))
        state.lighting = ap.lighting_from_vector(known.full(x0))
        return StageRecord(
            name,
            float(cost(x0[None])[0]),
            time.perf_counter() - t0,
            evaluations,
            curve,
            state.scene(),
        )

    # --- stage III: shape and expression, then colour coefficients --------------------
    def _shape(self, state: _State, work, rng, clock, progress) -> StageRecord:
        t0 = time.perf_counter()
        m, k, expr = self.fit_model, self.k_modes, self.expressions
        if self.batch is None:
            self.batch = ap.BatchAppearance(m)
        colours = ap.transformed_colours(self.base_colours, state.colour)
        scene = state.scene(work.camera)
        corr = state.corr

        def cost(pop):
            pop32 = pop.astype(np.float32)
            alpha, weights = pop32[:, :k], pop32[:, k:]
            verts = evaluate_shape(m, alpha, weights, expressions=expr)
            e_image = self.batch(verts, colours, scene, work)
            points = evaluate_shape(m, alpha, weights, vertices=corr.vertices, expressions=expr)
            e_marks = (
                np.array(
                    [
                        np.mean(
                            landmark_residuals(
                                view(p, scene.pose, work.camera).xy, work.landmarks, corr.weights
                            )
                            ** 2
                        )
                        for p in points
                    ]
                )
                / LANDMARK_NOISE**2
            )
            prior = np.sum(pop[:, :k] ** 2, axis=1) / max(k, 1)
            return e_image + LANDMARK_WEIGHT * e_marks + PRIOR_WEIGHT * prior

        x0 = np.concatenate([state.alpha, state.weights[expr]])
        lower = np.concatenate([np.full(k, -4.0), np.zeros(len(expr))])
        upper = np.concatenate([np.full(k, 4.0), np.ones(len(expr))])
        result = differential_evolution(
            cost,
            lower,
            upper,
            clock.settings(self.options, "shape"),
            rng=rng,
            centre=x0,
            spread=np.concatenate([np.full(k, SHAPE_SPREAD), np.full(len(expr), 0.1)]),
            seed_members=x0[None],
            callback=_reporter(progress, "shape"),
        )
        state.alpha = result.x[:k].astype(np.float32)
        state.weights = np.zeros(m.n_expressions, np.float32)
        state.weights[expr] = result.x[k:]
        state.vertices = m.shape(state.alpha, state.weights)
        return StageRecord(
            "shape",
            result.cost,
            time.perf_counter() - t0,
            result.evaluations,
            result.curve,
            state.scene(),
        )

    def _albedo(self, state: _State, work, rng, clock, progress) -> StageRecord:
        t0 = time.perf_counter()
        m = self.fit_model
        kc = m.n_colour_modes
        g = ap.gbuffer(m, state.vertices, state.scene(work.camera), work)

        def cost(pop):
            return np.array(
                [
                    ap.shaded_error(
                        g, ap.transformed_colours(m.colour(b), state.colour), state.lighting
                    )
                    + PRIOR_WEIGHT * float(b @ b) / kc
                    for b in pop
                ]
            )

        result = differential_evolution(
            cost,
            np.full(kc, -4.0),
            np.full(kc, 4.0),
            clock.settings(self.options, "albedo"),
            rng=rng,
            centre=np.zeros(kc),
            spread=1.0,
            seed_members=np.zeros((1, kc)),
            callback=_reporter(progress, "albedo"),
        )
        state.beta = result.x.astype(np.float32)
        return StageRecord(
            "albedo",
            result.cost,
            time.perf_counter() - t0,
            result.evaluations,
            result.curve,
            state.scene(),
        )

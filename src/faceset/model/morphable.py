"""The linear 3D morphable model (sec 3.3, eq 3.4-3.5) with expression blendshapes.

    S(alpha, w) = S_mean + sum_i alpha_i s_i + sum_j w_j e_j
    T(beta)     = T_mean + sum_i beta_i t_i

The shape and colour bases s_i, t_i carry their per-mode standard deviations sigma_i, so the
coefficients of the API are standard normal: the prior of eq 3.5, exp(-1/2 sum (a_i/sigma_i)^2)
in the paper's units, is exp(-1/2 |alpha|^2) here. Expression weights w_j scale blendshape
deltas e_j (ICT's ARKit-style shapes, weights in [0, 1]); for models whose expression basis is
a PCA (BFM 2017) they are standard normal like alpha.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ModelFormatError, ParameterError
from .data import ModelData, model_data

__all__ = ["DEFAULT_SKIN", "LinearShape", "MorphableModel", "evaluate_shape"]

# Colour of a model without a colour basis: a mid skin tone (RGB in [0, 1]); the parts that are
# not skin are painted by region-name prefix as the model's data file says (model/data/).
DEFAULT_SKIN = (0.78, 0.60, 0.50)
IRIS = (0.28, 0.18, 0.12)
IRIS_DEPTH_CM = 0.25  # eyeball vertices this close to its front are iris


@dataclass(frozen=True, eq=False)
class LinearShape:
    """The arrays eq 3.4 combines, without the rest of a model: a mean (N, 3), identity modes
    (K, N, 3) and expression deltas (E, N, 3), float32. A :class:`MorphableModel` holds the
    same three; a face asset is one too (its fitted face as the mean, no identity modes, its
    blendshapes' deltas), so that both are evaluated by :func:`evaluate_shape`."""

    mean: np.ndarray
    shape_basis: np.ndarray
    expression_basis: np.ndarray


def evaluate_shape(
    model: MorphableModel | LinearShape,
    alpha=None,
    expression=None,
    *,
    vertices: np.ndarray | None = None,
    expressions: np.ndarray | None = None,
) -> np.ndarray:
    """The linear shape (eq 3.4 with blendshapes): S = S_mean + sum_i alpha_i s_i + sum_j w_j e_j.

    ``model``: a :class:`MorphableModel` or any :class:`LinearShape`. ``alpha`` (K,) are the
    first K shape modes' coefficients, ``expression`` (E,) the weights of the first E
    expressions, or of the expressions listed in ``expressions``; either may be a batch,
    (P, K) and (P, E), for P shapes at once (P, n, 3). ``vertices`` evaluates only
    those vertices (n of them; default all N). The identity part is added first, then the
    expression part, each one matrix product in float32.
    """
    index = slice(None) if vertices is None else np.asarray(vertices)
    mean = model.mean[index]
    alpha = np.asarray(alpha if alpha is not None else (), dtype=np.float32)
    weights = np.asarray(expression if expression is not None else (), dtype=np.float32)
    batch = alpha.shape[:-1] if alpha.ndim > 1 else weights.shape[:-1] if weights.ndim > 1 else ()
    out_shape = (*batch, *mean.shape)
    out = np.broadcast_to(mean, out_shape).copy()
    k = alpha.shape[-1] if alpha.size else 0
    if k:
        basis = model.shape_basis[:k] if vertices is None else model.shape_basis[:k, index]
        out += (alpha.reshape(-1, k) @ basis.reshape(k, -1)).reshape(out_shape)
    e = weights.shape[-1] if weights.size else 0
    if e:
        chosen = (
            model.expression_basis[:e]
            if expressions is None
            else model.expression_basis[np.asarray(expressions)]
        )
        if vertices is not None:
            chosen = chosen[:, index]
        out += (weights.reshape(-1, e) @ chosen.reshape(e, -1)).reshape(out_shape)
    return out


@dataclass(frozen=True, eq=False)
class MorphableModel:
    """A morphable face model: arrays in model space (centimetres, +y up, +z to the camera).

    ``regions`` maps a part name to its vertex indices; ``landmarks`` holds the vertex of each
    of the 68 iBUG points (None when the model has no such markup).
    """

    name: str
    mean: np.ndarray  # (N, 3) float32
    shape_basis: np.ndarray  # (K, N, 3) float32, sigma folded in
    triangles: np.ndarray  # (T, 3) int32, counter-clockwise seen from outside
    expression_basis: np.ndarray = field(default=None)  # (E, N, 3) float32
    expression_names: tuple[str, ...] = ()
    colour_mean: np.ndarray | None = None  # (N, 3) float32 RGB in [0, 1]
    colour_basis: np.ndarray | None = None  # (Kc, N, 3) float32, sigma folded in
    uv: np.ndarray | None = None  # (U, 2) float32
    triangle_uv: np.ndarray | None = None  # (T, 3) int32 indices into uv
    landmarks: np.ndarray | None = None  # (68,) int32 vertex indices
    regions: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        # contiguous float32 arrays: the bases are used as (K, 3N) matrices in every instance
        for name in ("mean", "shape_basis", "expression_basis", "colour_mean", "colour_basis"):
            arr = getattr(self, name)
            if arr is not None:
                object.__setattr__(self, name, np.ascontiguousarray(arr, dtype=np.float32))
        n = self.mean.shape[0]
        if self.mean.shape != (n, 3):
            raise ModelFormatError(f"model {self.name}: mean shape must be (N, 3)")
        if self.expression_basis is None:
            object.__setattr__(self, "expression_basis", np.zeros((0, n, 3), np.float32))
        for name in ("shape_basis", "expression_basis", "colour_basis"):
            basis = getattr(self, name)
            if basis is not None and basis.shape[1:] != (n, 3):
                raise ModelFormatError(f"model {self.name}: {name} must be (K, {n}, 3)")
        if len(self.expression_names) != len(self.expression_basis):
            raise ModelFormatError(f"model {self.name}: one name per expression is needed")
        if self.colour_basis is not None and self.colour_mean is None:
            raise ModelFormatError(f"model {self.name}: a colour basis needs a colour mean")
        if self.triangles.size and (self.triangles.min() < 0 or self.triangles.max() >= n):
            raise ModelFormatError(f"model {self.name}: triangle indices out of range")
        if (self.uv is None) != (self.triangle_uv is None):
            raise ModelFormatError(f"model {self.name}: uv and triangle_uv go together")
        if self.landmarks is not None and (self.landmarks.min() < 0 or self.landmarks.max() >= n):
            raise ModelFormatError(f"model {self.name}: landmark indices out of range")

    @property
    def data(self) -> ModelData:
        """What faceset knows of this model kind: landmark tables, expression prefixes and
        presets, part names (model/data.py)."""
        return model_data(self.name, self.n_vertices)

    # --- sizes -----------------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return self.mean.shape[0]

    @property
    def n_shape_modes(self) -> int:
        return self.shape_basis.shape[0]

    @property
    def n_expressions(self) -> int:
        return self.expression_basis.shape[0]

    @property
    def n_colour_modes(self) -> int:
        return 0 if self.colour_basis is None else self.colour_basis.shape[0]

    @property
    def corner_uv(self) -> np.ndarray | None:
        """Texture coordinates of each triangle corner, (T, 3, 2), or None."""
        return None if self.uv is None else self.uv[self.triangle_uv]

    # --- instances -------------------------------------------------------------------
    @staticmethod
    def _combine(mean, basis, coefficients, what: str) -> np.ndarray:
        c = np.asarray(coefficients if coefficients is not None else (), dtype=np.float32).ravel()
        if len(c) > len(basis):
            raise ParameterError(f"{len(c)} {what} coefficients given, the model has {len(basis)}")
        if len(c) == 0:
            return mean.copy()
        return mean + (c @ basis[: len(c)].reshape(len(c), -1)).reshape(mean.shape)

    def shape(self, alpha=None, expression=None) -> np.ndarray:
        """Vertices (N, 3) for shape coefficients alpha and expression weights (eq 3.4);
        shorter vectors than the bases use the first modes (:func:`evaluate_shape`)."""
        for given, have, what in (
            (alpha, self.n_shape_modes, "shape coefficients"),
            (expression, self.n_expressions, "expression weights"),
        ):
            if given is not None and np.size(given) > have:
                raise ParameterError(f"{np.size(given)} {what} given, the model has {have}")
        return evaluate_shape(self, alpha, expression)

    def colour(self, beta=None) -> np.ndarray:
        """Per-vertex RGB (N, 3) in [0, 1] for colour coefficients beta (eq 3.4); a uniform
        skin tone where the model has no colour model (colour then comes from the photo)."""
        if self.colour_mean is None:
            if beta is not None and len(np.ravel(beta)):
                raise ParameterError(f"model {self.name} has no colour basis")
            return self.default_colours()
        return np.clip(self._combine(self.colour_mean, self.colour_basis, beta, "colour"), 0, 1)

    def default_colours(self) -> np.ndarray:
        """Uniform skin with the non-skin parts painted by name (eyeballs with an iris,
        teeth, mouth): the colour of a model that has no colour basis."""
        colours = np.broadcast_to(np.float32(DEFAULT_SKIN), (self.n_vertices, 3)).copy()
        data = self.data
        for region, idx in self.regions.items():
            for prefix, rgb in data.part_colours.items():
                if region.startswith(prefix):
                    colours[idx] = rgb
            if data.iris_part is not None and region.startswith(data.iris_part) and len(idx):
                front = self.mean[idx, 2] > self.mean[idx, 2].max() - IRIS_DEPTH_CM
                colours[idx[front]] = IRIS
        return colours

    def surface_indices(self) -> np.ndarray:
        """Indices of the vertices :meth:`surfaces` keeps, in the full model."""
        overlay = self.data.overlay_parts
        keep = [r for r in self.regions if not r.startswith(overlay)]
        if len(keep) == len(self.regions):
            return np.arange(self.n_vertices)
        mask = np.zeros(self.n_vertices, dtype=bool)
        for name in keep:
            mask[self.regions[name]] = True
        return np.flatnonzero(mask)

    def inner_triangles(self) -> np.ndarray:
        """(T,) bool: the triangles whose corners all lie in inner parts (the data file's
        ``inner_parts``)."""
        inner = np.zeros(self.n_vertices, dtype=bool)
        prefixes = self.data.inner_parts
        for name, index in self.regions.items():
            if name.startswith(prefixes):
                inner[index] = True
        return inner[self.triangles].all(axis=1)

    def surfaces(self) -> MorphableModel:
        """The model without the transparent overlay shells (ICT's tear film, eye blend and
        occlusion meshes), for rendering; unchanged when it has none. Made once per model
        object (the model is immutable)."""
        overlay = self.data.overlay_parts
        keep = [r for r in self.regions if not r.startswith(overlay)]
        if len(keep) == len(self.regions):
            return self
        if "_surfaces" not in self.__dict__:
            self.__dict__["_surfaces"] = self.restrict(keep)
        return self.__dict__["_surfaces"]

    def above_chin(self) -> MorphableModel:
        """The rendered surfaces (:meth:`surfaces`) without the neck: the vertices at or above
        the chin (landmark 8's height on the mean face), for drawing a fit over its photo,
        where the model's neck would lie over the person's collar; the surfaces themselves
        without landmarks. Made once per model object."""
        surfaces = self.surfaces()
        if self.landmarks is None:
            return surfaces
        if "_above_chin" not in self.__dict__:
            chin = self.mean[self.landmarks[8], 1]
            keep = surfaces.mean[:, 1] >= chin
            self.__dict__["_above_chin"] = surfaces.subset(keep, name=f"{self.name}[above chin]")
        return self.__dict__["_above_chin"]

    def instance(self, alpha=None, expression=None, beta=None) -> tuple[np.ndarray, np.ndarray]:
        """(vertices, colours) of one face: eq 3.4 for shape and colour, plus expressions."""
        return self.shape(alpha, expression), self.colour(beta)

    def sample(
        self,
        rng: np.random.Generator,
        shape_modes: int | None = None,
        colour_modes: int | None = None,
        scale: float = 1.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Random coefficients (alpha, beta) ~ N(0, scale^2) for the first modes (Fig 5.7b)."""
        k = self.n_shape_modes if shape_modes is None else min(shape_modes, self.n_shape_modes)
        kc = self.n_colour_modes if colour_modes is None else min(colour_modes, self.n_colour_modes)
        return (
            (rng.standard_normal(k) * scale).astype(np.float32),
            (rng.standard_normal(kc) * scale).astype(np.float32),
        )

    def expression_weights(self, weights: dict[str, float]) -> np.ndarray:
        """The weight vector for named expressions, e.g. {"jawOpen": 0.5}."""
        index = {name: i for i, name in enumerate(self.expression_names)}
        w = np.zeros(self.n_expressions, dtype=np.float32)
        for name, value in weights.items():
            if name not in index:
                raise ParameterError(
                    f"model {self.name} has no expression {name!r} "
                    f"(it has {', '.join(self.expression_names) or 'none'})"
                )
            w[index[name]] = value
        return w

    # --- lighter versions ----------------------------------------------------------
    def truncate(self, shape_modes: int | None = None, colour_modes: int | None = None):
        """The model with only the first K shape (and colour) modes (the paper used K = 70)."""
        for k in (shape_modes, colour_modes):
            if k is not None and k < 0:
                raise ParameterError(f"a mode count must be >= 0, got {k}")
        changes = {}
        if shape_modes is not None:
            changes["shape_basis"] = self.shape_basis[:shape_modes]
        if colour_modes is not None and self.colour_basis is not None:
            changes["colour_basis"] = self.colour_basis[:colour_modes]
        return replace(self, **changes)

    def restrict(self, region_names: str | list[str] | tuple[str, ...]) -> MorphableModel:
        """The model on the union of named regions: vertices re-indexed, triangles kept when
        all three corners remain, landmarks mapped (None if any landmark falls outside)."""
        names = [region_names] if isinstance(region_names, str) else list(region_names)
        unknown = [n for n in names if n not in self.regions]
        if unknown:
            raise ParameterError(
                f"model {self.name} has no region {unknown[0]!r} "
                f"(it has {', '.join(sorted(self.regions))})"
            )
        keep = np.zeros(self.n_vertices, dtype=bool)
        for n in names:
            keep[self.regions[n]] = True
        return self.subset(keep, name=f"{self.name}[{'+'.join(names)}]")

    def subset(self, keep: np.ndarray, name: str | None = None) -> MorphableModel:
        """The model on the vertices where the boolean mask ``keep`` is True."""
        new_index = np.full(self.n_vertices, -1, dtype=np.int64)
        new_index[keep] = np.arange(int(keep.sum()))
        tri_keep = np.all(keep[self.triangles], axis=1)
        triangles = new_index[self.triangles[tri_keep]].astype(np.int32)
        landmarks = None
        if self.landmarks is not None and np.all(keep[self.landmarks]):
            landmarks = new_index[self.landmarks].astype(np.int32)
        regions = {}
        for region, idx in self.regions.items():
            mapped = new_index[idx]
            mapped = mapped[mapped >= 0]
            if len(mapped):
                regions[region] = mapped.astype(np.int32)
        index = np.flatnonzero(keep)  # (np.take by index: 3x faster than a mask on axis 1)
        return replace(
            self,
            name=name or self.name,
            mean=self.mean[index],
            shape_basis=np.take(self.shape_basis, index, axis=1),
            expression_basis=np.take(self.expression_basis, index, axis=1),
            colour_mean=None if self.colour_mean is None else self.colour_mean[index],
            colour_basis=None
            if self.colour_basis is None
            else np.take(self.colour_basis, index, axis=1),
            triangles=triangles,
            triangle_uv=None if self.triangle_uv is None else self.triangle_uv[tri_keep],
            landmarks=landmarks,
            regions=regions,
        )

    def narrow_face(self) -> MorphableModel:
        """The lighter "narrow face area" level (ICT: 6,706 vertices), where the model has it."""
        if "narrow_face" not in self.regions:
            raise ParameterError(f"model {self.name} has no narrow face area")
        return self.restrict("narrow_face")

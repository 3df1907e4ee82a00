"""How much of Extended Yale B's side-lit gap is the fitted shape: photometric-stereo oracles.

    python bench/shape_oracle.py --fits RUN --out DIR
    python bench/validate.py --sets yaleb --recognisers eigenfaces --fits-from DIR --out NEW
    python bench/identity.py --set yaleb RUN NEW

``RUN``: an earlier ``bench/validate.py`` output with Extended Yale B (its fits). The first
command takes each subject's images lit from within 60 degrees of the camera (the ambient-only
image subtracted) and solves photometric stereo, I_k = rho n . l_k per pixel (least squares
over the lamps that light it, at least 8), in the input photo's frame. Against those normals it
prints the median angle of the fit's and of the **model-space oracle**'s: the identity
coefficients (all modes, zero expression, the fit's pose) whose rendered normals best match the
stereo's. It then prints eigenfaces on a Lambert harness: every test light rendered in the
input frame as rho (s + (1 - s) max(0, n . l)), rho = I_0 / (s + (1 - s) max(0, n . l_0)) (eq
3.7 with the ambient share s of the protocol; the input photo de-lit through the same normals),
with the fit's, the oracle's or the stereo's normals inside the face. Last it writes into
``DIR`` a copy of the fits whose identity is the oracle's, texture re-sampled and asset rebuilt,
for a paired ``validate`` run (the second command). The third prints dlib's figures on the
controlled base views of both (bench/identity.py).

These are oracles: they use the subject's other photos, which one photo does not have. They
bound what a better shape could give; docs/validation.md holds the figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from common import shared_dir

STEREO_CONE = 60.0  # degrees from the camera: the lamps photometric stereo uses
MIN_LAMPS = 8  # lamps that must light a pixel for its stereo normal
LIT = 0.02  # above the ambient-only image: a lamp lights the pixel
AMBIENT_SHARE = 0.068  # the protocol's, measured on Extended Yale B (docs/validation.md)
ORACLE_PRIOR = 1.0  # weight of |alpha| (in standard deviations) beside the normals' residual
FITS = "yaleb/synthetic/controlled/fits"


def grey(path) -> np.ndarray:
    from faceset.image.io import read_image

    return read_image(path)[..., :3].mean(-1) / 255.0


def photometric_stereo(tests, ambient: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (H, W, 3) in camera space and where they are defined, from the images of
    ``tests`` lit from within ``STEREO_CONE`` of the camera, less the ambient-only image."""
    from faceset.render.shading import light_vector

    near = [(light_vector(*t.condition("light")), t.path) for t in tests]
    near = [(v, p) for v, p in near if v[2] >= np.cos(np.radians(STEREO_CONE))]
    lamps = np.array([v for v, _ in near])
    images = np.array([np.clip(grey(p) - ambient, 0, None) for _, p in near])
    lit = (images > LIT).astype(float)
    normal_matrix = np.einsum("khw,ki,kj->hwij", lit, lamps, lamps) + 1e-6 * np.eye(3)
    b = np.linalg.solve(normal_matrix, np.einsum("khw,khw,ki->hwi", lit, images, lamps)[..., None])
    b = b[..., 0]
    length = np.linalg.norm(b, axis=-1, keepdims=True)
    valid = (lit.sum(0) >= MIN_LAMPS) & (length[..., 0] > 1e-3)
    normals = b / np.maximum(length, 1e-9)
    normals[~valid] = (0.0, 0.0, 1.0)
    return normals, valid


class NormalMaps:
    """The per-pixel normals of one fit's neutral face with any identity coefficients."""

    def __init__(self, model, result):
        from faceset.render import make_renderer

        self.model, self.scene = model, result.scene
        self.surfaces, self.keep = model.surfaces(), model.surface_indices()
        self.renderer = make_renderer(self.surfaces.triangles)

    def __call__(self, alpha) -> tuple[np.ndarray, np.ndarray]:
        """(H, W, 3) unit normals, (H, W) coverage."""
        rendering = self.renderer.render(self.model.shape(alpha, None)[self.keep], self.scene)
        return rendering.pixel_normals(self.surfaces.triangles), rendering.raster.mask


def model_oracle(normal_maps: NormalMaps, start, stereo, valid) -> np.ndarray:
    """The identity coefficients (all modes) whose normals best match ``stereo`` inside the
    fitted face: least squares on the normals' difference with an ``ORACLE_PRIOR`` on alpha,
    from the fit's coefficients."""
    from scipy.optimize import least_squares

    _, covered = normal_maps(start)
    inside = covered & valid
    target = stereo[inside]
    alpha0 = np.zeros(normal_maps.model.shape_basis.shape[0])
    alpha0[: len(start)] = start

    def residual(alpha):
        n, cover = normal_maps(alpha)
        difference = np.where(cover[inside][:, None], n[inside] - target, 0.0)
        return np.concatenate([difference.ravel(), ORACLE_PRIOR * alpha])

    return least_squares(residual, alpha0, diff_step=1e-2, max_nfev=25).x.astype(np.float32)


def median_angle(a: np.ndarray, b: np.ndarray, where: np.ndarray) -> float:
    cosine = np.clip((a[where] * b[where]).sum(1), -1, 1)
    return float(np.degrees(np.median(np.arccos(cosine))))


def relit(photo: np.ndarray, normals: np.ndarray, input_lamp, lamp) -> np.ndarray:
    """The photo de-lit through ``normals`` under its lamp and lit by ``lamp`` (eq 3.7)."""
    s = AMBIENT_SHARE
    albedo = photo / (s + (1 - s) * np.clip(normals @ input_lamp, 0, None))
    return np.clip(albedo * (s + (1 - s) * np.clip(normals @ lamp, 0, None)), 0, 1)


def oracle_fits(model, run: Path, out: Path, alphas: dict) -> None:
    """``run``'s fits copied into ``out`` with each fit's identity replaced by the oracle's:
    the texture re-sampled (and de-lit) on the oracle's mesh, the fit, the face asset and the
    make key written again (so that ``faceset make`` reuses them as they are: a key of an
    older asset format would have it re-texture the saved fit)."""
    from faceset import reconstruct as rc

    shutil.copytree(run / FITS, out / FITS)
    for name, alpha in alphas.items():
        photo_path = next((run / "yaleb/inputs").glob(f"{name}.*"))
        photo = rc.read_photo(photo_path)
        first = out / FITS / name
        restarts = sorted(d for d in first.glob("fit[0-9]*") if d.is_dir())
        for fit, fit_dir in enumerate([first, *restarts]):
            key = rc.store.read_key(fit_dir)
            saved = rc.store.load(fit_dir, model, photo)
            result = saved.fit
            coefficients = dataclasses.replace(result.scene.coefficients, shape=alpha)
            scene = result.scene.replace(coefficients=coefficients)
            vertices = model.shape(alpha, coefficients.expression)
            oracle = dataclasses.replace(
                saved, fit=dataclasses.replace(result, scene=scene, vertices=vertices)
            )
            oracle = rc.texture(
                oracle, size=key["fit"]["texture_size"], method=key["fit"]["texture"]
            )
            oracle = rc.bake(
                oracle,
                identity=name,
                source=photo_path.name,
                blendshapes=key["blendshapes"],
                framing=key["framing"],
                fit=fit,
            )
            oracle.save(fit_dir)
            rc.store.write_key(fit_dir, key)


def harness(run: Path, out: Path) -> None:
    from faceset.fitting.pipeline import FitResult
    from faceset.image.io import read_image
    from faceset.model.store import load_model
    from faceset.render.shading import light_vector
    from faceset.validate.faces import aligned_grey, find_landmarks
    from faceset.validate.labels import condition_bin, read_labels, split
    from faceset.validate.recognition import accuracy_by_bin, eigenfaces

    data = shared_dir() / "data" / "yaleb-dev"
    images, factor = read_labels(data / "labels.csv", data)
    splits = split(images, factor)
    ambient = {im.identity: im.path for im in images if im.ambient_only}
    conditions = sorted({t.condition(factor) for _, tests in splits.values() for t in tests})
    model = load_model(None)
    cache = out / "oracle_alpha.npz"
    alphas = dict(np.load(cache)) if cache.exists() else {}
    gallery, probes, truth, bins = defaultdict(list), [], [], []
    for name, (frontal, tests) in splits.items():
        rgb = read_image(frontal.path)
        marks, _ = find_landmarks(rgb, frontal.box)
        photo = grey(frontal.path)
        stereo, valid = photometric_stereo(tests, grey(ambient[name]))
        result = FitResult.load(run / FITS / name)
        normal_maps = NormalMaps(model, result)
        if name not in alphas:
            alphas[name] = model_oracle(normal_maps, result.scene.coefficients.shape, stereo, valid)
        fitted, fit_cover = normal_maps(result.scene.coefficients.shape)
        oracle, oracle_cover = normal_maps(alphas[name])
        print(
            f"{name}: median angle to photometric stereo, fit "
            f"{median_angle(fitted, stereo, fit_cover & valid):.1f}, oracle "
            f"{median_angle(oracle, stereo, oracle_cover & valid):.1f} degrees",
            flush=True,
        )
        variants = {
            "the fit's normals": np.where(fit_cover[..., None], fitted, stereo),
            "the model-space oracle's": np.where(oracle_cover[..., None], oracle, stereo),
            "photometric stereo's": stereo,
        }
        input_lamp = light_vector(*frontal.condition(factor))
        gallery["frontal only"].append((aligned_grey(rgb, marks), name))
        for variant, normals in variants.items():
            gallery[variant].append(gallery["frontal only"][-1])
            for condition in conditions:
                view = relit(photo, normals, input_lamp, light_vector(*condition))
                view = np.where(valid, view, photo * AMBIENT_SHARE)
                view = np.repeat(np.round(view * 255).astype(np.uint8)[..., None], 3, -1)
                gallery[variant].append((aligned_grey(view, marks), name))
        for t in tests:
            probes.append(aligned_grey(read_image(t.path), marks))
            truth.append(name)
            bins.append(condition_bin(factor, t.condition(factor)))
    out.mkdir(parents=True, exist_ok=True)
    np.savez(cache, **alphas)
    print("\neigenfaces, the Lambert harness (base views only):")
    for variant, faces in gallery.items():
        predicted = eigenfaces(
            np.array([v for v, _ in faces]), [i for _, i in faces], np.array(probes)
        )
        cells = "  ".join(
            f"{b} {c[0]}/{c[1]}" for b, c in accuracy_by_bin(predicted, truth, bins).items()
        )
        print(f"  {variant:26s} {cells}")
    if (out / FITS).exists():
        sys.exit(f"{out / FITS} exists: the oracle fits are written into a new --out")
    oracle_fits(model, run, out, alphas)
    print(f"\nthe oracle's fits: {out / FITS}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--fits", type=Path, required=True, help="an earlier bench/validate.py --out"
    )
    parser.add_argument("--out", type=Path, required=True, help="the oracle coefficients and fits")
    args = parser.parse_args()
    harness(args.fits, args.out)


if __name__ == "__main__":
    main()

"""Do the default ``faceset make`` views look like real photos of the person? Figures on
every person of ``../shared/data/photos-dev`` (their most frontal photo as input, the default
spec with a fixed set of random views), and a contact sheet per person.

    python bench/realism.py --out bench-out/realism/NAME [--views 12] [--persons person01,...]

The fits are kept in ``--fits`` (default ``bench-out/realism/fits``) and reused: every run
re-textures them and builds the face assets again, so a run measures the texture and
rendering code of the checkout, not a new fit (the photo make chose is kept beside the fit,
``chosen.txt``, and given back to make instead of its quick fits of every photo). Per person,
then over all images:

- **detected**: the share of views in which dlib's HOG detector finds the face (target >= 0.98);
- **label NME**: dlib's 68 landmarks predicted on the view against the view's own landmark
  labels, mean distance over the labels' inter-ocular (outer eye corners) distance (target:
  median <= 0.05);
- **identity ratio**: per view, the mean dlib descriptor distance to the person's *other*
  photos over the same mean for the input photo (references within ``NEAR_COPY`` of the input
  are near copies and dropped); targets <= 1.05 over all views, <= 1.0 within 10 degrees of
  frontal;
- the **artefact audit**, one figure per artefact class where one can be defined:
  ``glasses`` (views of persons whose glasses were found: the share of the band from the brows
  to the lower eyelids that is not skin), ``ears`` (the CIE Lab distance Delta E between the
  ears' and the cheeks' albedo texels, weighted by how much the views draw of each),
  ``collar`` (the share of the rendered head's pixels within half an inter-ocular distance
  under the jaw line that are off the skin's hue or lighter than it: a collar, not the jaw's
  shadow), ``ghost`` (MediaPipe's person mask on the view,
  above the chin and more than half an inter-ocular distance away from the rendered head,
  over the rendered head's area: a second head beside the turned one; only with mediapipe),
  ``backdrop`` (the room behind the view against the photo's own beyond one gain:
  :func:`backdrop_change`; only with mediapipe), ``halo`` (the room within 3 pixels of the
  rendered head against the room's own gain: :func:`halo_change`; only with mediapipe),
  ``skin`` (the share of the face inside the jaw and under the brows, eyes and mouth left
  out, that is not skin; at |yaw| >= 20, where the unseen cheek shows) and ``edge`` (the
  mean Delta E across the rendered head's outline, two pixels inside against two outside: a
  hard cut shows as a large step) and ``mouth`` (views with an open mouth: the share of the
  rendered pixels inside the inner lips, landmarks 60-67, whose colour no real mouth has,
  :func:`mouth_audit`; ``mouth_blue`` and ``mouth_dark`` its two
  parts, ``mouth_photo`` the same figure on the input photo where it shows an open mouth;
  ``--expressions open_mouth,photo`` renders views that open the mouth). "Not skin":
  farther than ``SKIN_SIGMAS`` robust standard deviations in Lab chroma (a, b) from the
  view's own cheeks, or darker by more than ``DARK_SIGMAS`` in lightness; the cheeks are lit
  as the rest of the face, so shading is mostly normalised away.

Figures are printed and written to ``OUT/realism.json``; sheets to ``OUT/sheets/``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from common import REPO, shared_dir

NEAR_COPY = 0.25  # dlib distance under which a reference counts as a copy of the input
SKIN_SIGMAS = 4.0
DARK_SIGMAS = 4.0
MIN_SIGMA = 1.5  # Lab units
FRONTAL = 10.0  # degrees: "within 10 degrees of frontal" (yaw and pitch combined)
TURNED = 20.0  # |yaw| from which the unseen cheek shows
SEED = 27
VIEW_FIGURES = (  # one value a view; "ears" is one a person (the texture's, not a view's)
    "detected",
    "nme",
    "ratio",
    "ratio_matched",
    "ratio_frontal",
    "skin",
    "skin_turned",
    "collar",
    "glasses",
    "ghost",
    "backdrop",
    "halo",
    "edge",
    "mouth",
    "mouth_blue",
    "mouth_dark",
)
CHOSEN = "chosen.txt"  # beside a kept fit: the photo make chose


def person_folders(data: Path, persons: list[str] | None) -> list[Path]:
    folders = sorted(p for p in data.iterdir() if p.is_dir() and p.name.startswith("person"))
    return [p for p in folders if persons is None or p.name in persons]


def view_rows(count: int) -> list[dict]:
    """``count`` random views within the default spec's random ranges (a fixed draw)."""
    from faceset.dataset.spec import DEFAULTS
    from faceset.dataset.views import random_views

    rnd = DEFAULTS["random"]
    ranges = {
        "yaw": tuple(rnd["yaw"]),
        "pitch": tuple(rnd["pitch"]),
        "roll": tuple(rnd["roll"]),
        "light_azimuth": tuple(rnd["azimuth"]),
        "light_elevation": tuple(rnd["elevation"]),
    }
    rows = []
    for v in random_views(count, ranges, SEED):
        rows.append(
            {
                "yaw": v.yaw,
                "pitch": v.pitch,
                "roll": v.roll,
                "light_azimuth": v.light_azimuth,
                "light_elevation": v.light_elevation,
            }
        )
    return rows


def make(
    out: Path, fits: Path, folders: list[Path], count: int, expressions: list[str] | None = None
) -> None:
    """The dataset of every person in ``out/dataset``, from the fits kept in ``fits``: a kept
    fit is copied in without its face asset, so that make re-textures it; ``expressions``:
    the spec's (default: the default spec's)."""
    from faceset.dataset.asset import ASSET_FILE
    from faceset.dataset.make import make_dataset
    from faceset.dataset.reader import fit_folder
    from faceset.dataset.spec import DatasetSpec
    from faceset.model import load_model

    inputs = out / "inputs"
    dataset = out / "dataset"
    for path in (inputs, dataset):
        if path.exists():
            shutil.rmtree(path)
    inputs.mkdir(parents=True)
    for folder in folders:
        (inputs / folder.name).symlink_to(folder)
        kept = fits / folder.name
        if kept.is_dir():
            shutil.copytree(kept, fit_folder(dataset, folder.name))
            (fit_folder(dataset, folder.name) / ASSET_FILE).unlink(missing_ok=True)
    chosen = {f.name: fits / f.name / CHOSEN for f in folders}
    if all(c.exists() for c in chosen.values()):
        # the photo make chose before (its quick fits of every photo cost more than the
        # re-texturing): make.choose_photo answers from the kept choice
        import faceset.dataset.make as make_module

        def kept_choice(model, identity, options, quiet):
            return next(p for p in identity.photos if p.name == chosen[identity.name].read_text())

        make_module.choose_photo = kept_choice
    spec = {"views": view_rows(count), "outputs": ["mask"]}
    if expressions:
        spec["expressions"] = expressions
    spec = DatasetSpec.parse(spec)
    start = time.perf_counter()
    make_dataset(inputs, dataset, spec, load_model("ict"), workers=1)
    print(f"make: {time.perf_counter() - start:.1f} s", file=sys.stderr)
    from faceset.dataset.reader import open_dataset

    sources = {r["identity"]: r["source"] for r in open_dataset(dataset).rows()}
    for folder in folders:
        made = fit_folder(dataset, folder.name)
        if not (fits / folder.name).is_dir() and made.is_dir():
            shutil.copytree(made, fits / folder.name, ignore=shutil.ignore_patterns(ASSET_FILE))
        if folder.name in sources:
            (fits / folder.name / CHOSEN).write_text(sources[folder.name])


def face_of(rgb: np.ndarray, max_side: int = 1000):
    """dlib's face (box, 68 landmarks, descriptor) of the largest HOG face in an RGB photo
    (scaled to at most ``max_side``), or None."""
    from faceset.image.detect import detect_faces
    from faceset.image.identity import face_descriptor
    from faceset.image.landmarks import predict_landmarks

    scale = min(1.0, max_side / max(rgb.shape[:2]))
    if scale < 1:
        rgb = cv2.resize(rgb, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    boxes = detect_faces(np.ascontiguousarray(rgb), "hog")
    if not boxes:
        return None
    box = max(boxes, key=lambda b: b.area)
    marks = predict_landmarks(rgb, box)
    return box, marks, face_descriptor(rgb, marks, box)


class IdentityReference:
    """A person's other photos as identity references for views made from ``source``: their
    dlib descriptors (near copies of the input dropped) and the input photo's mean distance to
    them, the identity ratio's denominator."""

    def __init__(self, others: dict[str, np.ndarray], base_mean: float):
        self.others = others
        self.base_mean = base_mean

    @classmethod
    def of(cls, own: dict[str, np.ndarray], source: str) -> IdentityReference:
        from faceset.image.identity import descriptor_distance

        base = own.get(source)
        others = {k: v for k, v in own.items() if k != source}
        if base is not None:
            others = {k: v for k, v in others.items() if descriptor_distance(v, base) >= NEAR_COPY}
        reference = cls(others, float("nan"))
        if base is not None and others:
            reference.base_mean = reference.mean_distance(base)
        return reference

    def mean_distance(self, descriptor: np.ndarray | None) -> float:
        """The mean dlib distance of a descriptor to the other photos (NaN: none)."""
        from faceset.image.identity import descriptor_distance

        if descriptor is None or not self.others:
            return float("nan")
        return float(np.mean([descriptor_distance(descriptor, v) for v in self.others.values()]))

    def ratio(self, descriptor: np.ndarray) -> float:
        """The identity ratio of a view's descriptor: its mean distance over the input's."""
        return self.mean_distance(descriptor) / self.base_mean


def face_at(img: np.ndarray, marks: np.ndarray):
    """dlib's face on a view whose landmark labels are ``marks``: the HOG box holding the
    labels' centre, its 68 predicted landmarks and descriptor; None if no such box."""
    from faceset.image.detect import detect_faces
    from faceset.image.identity import face_descriptor
    from faceset.image.landmarks import predict_landmarks

    boxes = detect_faces(np.ascontiguousarray(img), "hog")
    centre = (marks.min(0) + marks.max(0)) / 2
    box = None
    for b in boxes:
        if b.x <= centre[0] <= b.x + b.width and b.y <= centre[1] <= b.y + b.height:
            box = b
    if box is None:
        return None
    found = predict_landmarks(img, box)
    return found, face_descriptor(img, found, box)


def photo_at_scale(path: Path, scale: float) -> np.ndarray | None:
    """The dlib descriptor of the photo at ``path`` resized by ``scale`` (area averaging): the
    input photo with its face as large as in the views; None where no face is found."""
    from faceset.image.io import read_image

    rgb = read_image(path)
    if scale < 1:
        rgb = cv2.resize(rgb, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    face = face_of(rgb, max_side=max(rgb.shape[:2]))
    return None if face is None else face[2]


def references(cache: Path, folders: list[Path]) -> dict[str, dict[str, np.ndarray]]:
    """Every photo's dlib descriptor, per person (cached in ``cache``)."""
    from faceset.image.io import read_image

    known = {}
    if cache.exists():
        known = {k: v for k, v in np.load(cache).items()}
    out: dict[str, dict[str, np.ndarray]] = {}
    changed = False
    for folder in folders:
        out[folder.name] = {}
        for photo in sorted(folder.iterdir()):
            key = f"{folder.name}/{photo.name}"
            if key not in known:
                face = face_of(read_image(photo))
                known[key] = np.full(128, np.nan) if face is None else face[2]
                changed = True
            if np.isfinite(known[key]).all():
                out[folder.name][photo.name] = known[key]
    if changed:
        np.savez(cache, **known)
    return out


def _lab(rgb: np.ndarray) -> np.ndarray:
    """CIE Lab (L in 0-100) of RGB in [0, 1] (..., 3), in the image's own shape."""
    from faceset.texture.hair import lab

    return lab(rgb).reshape(rgb.shape).astype(np.float32)


def _poly(shape, points, closed=True) -> np.ndarray:
    mask = np.zeros(shape, np.uint8)
    cv2.fillPoly(mask, [np.round(points).astype(np.int32)], 1)
    return mask.astype(bool)


def _hull(shape, points) -> np.ndarray:
    mask = np.zeros(shape, np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(np.round(points).astype(np.int32)), 1)
    return mask.astype(bool)


class SkinModel:
    """Robust skin colour of one view's cheeks: median and MAD of Lab."""

    def __init__(self, lab: np.ndarray, cheeks: np.ndarray):
        samples = lab[cheeks]
        self.ok = len(samples) >= 20
        if self.ok:
            self.median = np.median(samples, axis=0)
            self.sigma = np.maximum(1.4826 * np.median(np.abs(samples - self.median), 0), MIN_SIGMA)

    def not_skin(self, lab: np.ndarray, dark: bool = True) -> np.ndarray:
        """Off the skin's chroma, or darker than it (``dark``) / lighter than it (not)."""
        z = (lab - self.median) / self.sigma
        chroma = np.sqrt(z[..., 1] ** 2 + z[..., 2] ** 2)
        if dark:
            return (chroma > SKIN_SIGMAS) | (z[..., 0] < -DARK_SIGMAS)
        return (chroma > SKIN_SIGMAS) | (z[..., 0] > DARK_SIGMAS)


def view_regions(shape, marks: np.ndarray) -> dict[str, np.ndarray]:
    """Masks of a view's face parts from its 68 landmark labels."""
    iod = float(np.linalg.norm(marks[36] - marks[45]))
    eyes = _hull(shape, marks[36:42]) | _hull(shape, marks[42:48])
    eyes = cv2.dilate(eyes.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    mouth = _hull(shape, marks[48:60])
    brows = np.zeros(shape, np.uint8)
    for part in (marks[17:22], marks[22:27]):
        cv2.polylines(brows, [np.round(part).astype(np.int32)], False, 1, max(1, round(0.08 * iod)))
    jaw = marks[0:17]
    top = np.concatenate([jaw, marks[26:16:-1]])
    face = _poly(shape, top) & ~eyes & ~mouth & ~brows.astype(bool)
    pairs = ((1, 30), (2, 30), (15, 30), (14, 30))
    cheek_hull = np.concatenate(
        [marks[36:48], marks[31:36], [(marks[a] + marks[b]) / 2 for a, b in pairs]]
    )
    cheeks = _hull(shape, cheek_hull) & ~eyes & ~mouth
    # from the brows down to the lower eyelids, between the outer brow ends
    band_top = np.concatenate([marks[17:27], marks[[45, 46, 47, 42, 39, 40, 41, 36]]])
    band = _poly(shape, band_top) & ~eyes
    # under the jaw line: the band of half an iod below landmarks 3..13
    under = np.zeros(shape, np.uint8)
    low = marks[3:14]
    below = np.concatenate([low, (low + np.array([0.0, 0.5 * iod]))[::-1]])
    cv2.fillPoly(under, [np.round(below).astype(np.int32)], 1)
    return {
        "face": face,
        "cheeks": cheeks,
        "brow_band": band,
        "under_jaw": under.astype(bool),
        "iod": iod,
    }


def _selfie():
    try:
        with _Quiet():
            from mediapipe.python.solutions import selfie_segmentation

            return selfie_segmentation.SelfieSegmentation(model_selection=0)
    except ImportError:
        return None


class _Quiet:
    def __enter__(self):
        import os

        sys.stderr.flush()
        self.saved = os.dup(2)
        self.null = open(os.devnull, "w")
        os.dup2(self.null.fileno(), 2)

    def __exit__(self, *exc):
        import os

        os.dup2(self.saved, 2)
        os.close(self.saved)
        self.null.close()


def outline_step(lab: np.ndarray, alpha: np.ndarray) -> float:
    """Mean Delta E between the image two pixels inside and two outside the rendered outline,
    along its normal (the gradient of the smoothed coverage)."""
    a = cv2.GaussianBlur(alpha.astype(np.float32), (0, 0), 1.0)
    gy, gx = np.gradient(a)
    norm = np.hypot(gx, gy)
    edge = (alpha > 0.3) & (alpha < 0.7) | (
        (alpha > 0.5)
        & ~cv2.erode((alpha > 0.5).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    )
    ys, xs = np.nonzero(edge & (norm > 1e-3))
    if not len(ys):
        return float("nan")
    nx, ny = gx[ys, xs] / norm[ys, xs], gy[ys, xs] / norm[ys, xs]  # toward the inside
    h, w = alpha.shape
    inside = np.stack([np.clip(ys + 2 * ny, 0, h - 1), np.clip(xs + 2 * nx, 0, w - 1)], 1)
    outside = np.stack([np.clip(ys - 2 * ny, 0, h - 1), np.clip(xs - 2 * nx, 0, w - 1)], 1)
    li = lab[np.round(inside[:, 0]).astype(int), np.round(inside[:, 1]).astype(int)]
    lo = lab[np.round(outside[:, 0]).astype(int), np.round(outside[:, 1]).astype(int)]
    return float(np.linalg.norm(li - lo, axis=1).mean())


def backdrop_change(view: np.ndarray, frame: np.ndarray, room: np.ndarray) -> float:
    """How much the room behind a view differs from the photo's own beyond one gain: over the
    ``room`` pixels (the photo's frame where it shows no person, away from the rendered head),
    the mean absolute deviation from its median of log((L_view + 1) / (L_frame + 1)), L the
    CIE lightness. A relit wall changes by one factor (0); a backdrop dragged along the turned
    outline, or rays of light drawn across it, do not. NaN with fewer than 50 such pixels."""
    if room.sum() < 50:
        return float("nan")
    lv = _lab(view.astype(np.float32) / 255.0)[..., 0][room]
    lf = _lab(frame.astype(np.float32) / 255.0)[..., 0][room]
    r = np.log((lv + 1.0) / (lf + 1.0))
    return float(np.mean(np.abs(r - np.median(r))))


def halo_change(view: np.ndarray, frame: np.ndarray, near: np.ndarray, far: np.ndarray) -> float:
    """How much the room just beside the rendered head (``near``) is lit otherwise than the
    room beyond it (``far``): the mean absolute deviation over ``near`` of log((L_view + 1) /
    (L_frame + 1)) from its median over ``far`` (L the CIE lightness). A band relit as the
    head instead of the wall (a bright halo on the lamp's side) deviates; a wall relit by one
    gain does not. NaN with fewer than 20 near or 50 far pixels."""
    if near.sum() < 20 or far.sum() < 50:
        return float("nan")
    lv = _lab(view.astype(np.float32) / 255.0)[..., 0]
    lf = _lab(frame.astype(np.float32) / 255.0)[..., 0]
    r = np.log((lv + 1.0) / (lf + 1.0))
    return float(np.mean(np.abs(r[near] - np.median(r[far]))))


MOUTH_MIN_PIXELS = 20  # rendered pixels inside the inner lips: fewer, too few to judge
MOUTH_OPEN = 0.04  # of the squared inter-ocular distance: a smaller inner-lip area is closed
MOUTH_HUE = (-30.0, 100.0)  # degrees of CIE Lab hue, red (about 20-40) to ivory (about 90)
MOUTH_CHROMA = 6.0  # Lab chroma below which a colour has no hue to be off
MOUTH_BLUE = 0.0  # Lab b*: below it a colour is cooler than neutral grey (blue-grey)
MOUTH_DARK = 0.3  # of the lips' median lightness: darker, a mouth's interior is black


def mouth_audit(lab: np.ndarray, marks: np.ndarray, covered: np.ndarray) -> dict | None:
    """The share of an open mouth's pixels whose colour is implausible for a mouth, in an
    image's CIE Lab ``lab`` (H, W, 3) with its 68 landmarks ``marks``, over the ``covered``
    pixels (the rendered head) inside the inner lips (landmarks 60-67); None where the mouth
    is closed (the inner lips enclose less than ``MOUTH_OPEN`` of the squared outer-eye-corner
    distance, or fewer than ``MOUTH_MIN_PIXELS`` pixels). A mouth's colours run from the red of the
    lips, gums and tongue to the ivory of teeth, all warmer than grey, and its interior is
    dark but lit by what enters it: a pixel is

    - ``blue`` where it is off that range: b* < ``MOUTH_BLUE``, or chroma C* = sqrt(a*^2 +
      b*^2) at least ``MOUTH_CHROMA`` with hue atan2(b*, a*) outside ``MOUTH_HUE``;
    - ``dark`` where L* < ``MOUTH_DARK`` L_lips, L_lips the median lightness of the lips
      (between the outer lips, 48-59, and the inner ones) lit by the same light;

    and ``mouth`` is the share that is either."""
    inner = _poly(lab.shape[:2], marks[60:68]) & covered
    iod = float(np.linalg.norm(marks[36] - marks[45]))
    if inner.sum() < max(MOUTH_MIN_PIXELS, MOUTH_OPEN * iod**2):
        return None
    lips = _poly(lab.shape[:2], marks[48:60]) & ~_poly(lab.shape[:2], marks[60:68]) & covered
    if lips.sum() < MOUTH_MIN_PIXELS:
        return None
    lightness, a, b = lab[..., 0][inner], lab[..., 1][inner], lab[..., 2][inner]
    hue = np.degrees(np.arctan2(b, a))
    off_hue = (np.hypot(a, b) >= MOUTH_CHROMA) & ((hue < MOUTH_HUE[0]) | (hue > MOUTH_HUE[1]))
    blue = off_hue | (b < MOUTH_BLUE)
    dark = lightness < MOUTH_DARK * float(np.median(lab[..., 0][lips]))
    return {
        "mouth": float((blue | dark).mean()),
        "mouth_blue": float(blue.mean()),
        "mouth_dark": float(dark.mean()),
    }


def ear_and_cheek_texels(asset):
    """(H, W) bool masks of the ears' (texture/ears.py) and the cheeks' texels of an asset's
    atlas (ICT)."""
    from faceset.model import load_model
    from faceset.texture.extract import prepared_atlas

    atlas = prepared_atlas(load_model("ict"), asset.albedo.shape[0])
    return atlas.ears, atlas.cheeks


def ear_delta(asset, ears, cheeks) -> float:
    """Delta E (Lab) of the opacity-weighted mean albedo of the ears against the cheeks'."""
    lab = _lab(asset.albedo)
    weight = np.ones(asset.albedo.shape[:2], np.float32) if asset.opacity is None else asset.opacity
    e = (lab[ears] * weight[ears][:, None]).sum(0) / max(weight[ears].sum(), 1e-6)
    c = lab[cheeks].mean(0)
    return float(np.linalg.norm(e - c))


def measure(out: Path, folders: list[Path], refs) -> dict:
    from faceset.dataset.asset import ASSET_FILE, FaceAsset
    from faceset.dataset.reader import open_dataset
    from faceset.dataset.spec import DEFAULTS
    from faceset.image.io import read_image

    dataset = open_dataset(out / "dataset")
    table = dataset.rows()
    selfie = _selfie()
    sheets = out / "sheets"
    sheets.mkdir(exist_ok=True)
    persons = {}
    ears = cheeks = None
    for folder in folders:
        name = folder.name
        rows = [r for r in table if r["identity"] == name]
        if not rows:
            print(f"{name}: no views (skipped)", file=sys.stderr)
            continue
        asset = FaceAsset.load(dataset.fit_folder(name) / ASSET_FILE)
        if ears is None:
            ears, cheeks = ear_and_cheek_texels(asset)
        source = rows[0]["source"]
        identity = IdentityReference.of(refs[name], source)
        scale = DEFAULTS["size"] / max(asset.frame_size)  # photo pixels to the views'
        matched = identity.mean_distance(photo_at_scale(folder / source, scale))
        fit_json = dataset.fit(name)
        glasses = bool(((fit_json.get("fidelity") or {}).get("glasses") or {}).get("detected"))
        per = {k: [] for k in VIEW_FIGURES}
        frame = (asset.original_at(DEFAULTS["size"]) * 255).round().astype(np.uint8)
        room = None  # the photo's frame where no person is (MediaPipe), for the backdrop
        if selfie is not None:
            with _Quiet():
                room = selfie.process(np.ascontiguousarray(frame)).segmentation_mask < 0.5
        tiles = []
        for r in rows:
            img = read_image(dataset.image_path(r["file_name"]))
            alpha = read_image(dataset.image_path(r["mask_file"])).astype(np.float32) / 255.0
            alpha = alpha[..., 0] if alpha.ndim == 3 else alpha
            marks = np.asarray(r["landmarks"], float).reshape(68, 2)
            rgb = img.astype(np.float32) / 255.0
            lab = _lab(rgb)
            regions = view_regions(img.shape[:2], marks)
            skin = SkinModel(lab, regions["cheeks"] & (alpha > 0.5))
            if skin.ok:
                bad = skin.not_skin(lab)
                face = regions["face"] & (alpha > 0.5)
                if face.any():
                    per["skin"].append(float(bad[face].mean()))
                    if abs(r["yaw"]) >= TURNED:
                        per["skin_turned"].append(float(bad[face].mean()))
                under = regions["under_jaw"] & (alpha > 0.5)
                if under.sum() > 10:  # a collar is lighter or of another hue; shadow is not
                    per["collar"].append(float(skin.not_skin(lab[under], dark=False).mean()))
                band = regions["brow_band"] & (alpha > 0.5)
                if glasses and band.any():
                    per["glasses"].append(float(bad[band].mean()))
            per["edge"].append(outline_step(lab, alpha))
            for k, v in (mouth_audit(lab, marks, alpha > 0.5) or {}).items():
                per[k].append(v)
            if selfie is not None:
                with _Quiet():
                    seg = selfie.process(np.ascontiguousarray(img)).segmentation_mask
                person = seg > 0.5
                grow = max(3, int(regions["iod"]))
                near = cv2.dilate((alpha > 0.5).astype(np.uint8), np.ones((grow, grow), np.uint8))
                above = np.arange(img.shape[0])[:, None] < marks[8, 1]
                ghost = person & ~near.astype(bool) & above
                per["ghost"].append(float(ghost.sum() / max((alpha > 0.5).sum(), 1)))
                if room is not None and room.shape == img.shape[:2]:
                    per["backdrop"].append(backdrop_change(img, frame, room & ~near.astype(bool)))
                    band = cv2.dilate((alpha > 0.05).astype(np.uint8), np.ones((7, 7), np.uint8))
                    beside = room & ~person & (alpha == 0) & band.astype(bool)
                    far = room & ~person & ~near.astype(bool)
                    per["halo"].append(halo_change(img, frame, beside, far))
            face = face_at(img, marks)
            per["detected"].append(face is not None)
            if face is not None:
                found, descriptor = face
                iod = np.linalg.norm(marks[36] - marks[45])
                per["nme"].append(float(np.linalg.norm(found - marks, axis=1).mean() / iod))
                ratio = identity.ratio(descriptor)
                per["ratio"].append(ratio)
                per["ratio_matched"].append(ratio * identity.base_mean / matched)
                if np.hypot(r["yaw"], r["pitch"]) <= FRONTAL:
                    per["ratio_frontal"].append(ratio)
            tile = img.copy()
            cv2.putText(
                tile,
                f"{r['yaw']:+.0f}/{r['pitch']:+.0f}",
                (2, 10),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.3,
                (255, 255, 0),
                1,
            )
            tiles.append(tile)
        per["ears"] = [ear_delta(asset, ears, cheeks)]
        per["glasses_found"] = [glasses]
        per["mouth_photo"] = photo_mouth(folder / source, dataset.fit_folder(name))
        persons[name] = {"source": source, "references": len(identity.others), **per}
        _sheet(sheets / f"{name}.png", read_image(folder / source), tiles)
        print(_line(name, per), flush=True)
    return persons


def photo_mouth(photo: Path, fit: Path) -> list[float]:
    """:func:`mouth_audit`'s ``mouth`` on the input photo with its fitted landmarks (a real
    mouth's figure), [] where the photo's mouth is closed."""
    from faceset.image.io import read_image

    marks = np.asarray(json.loads((fit / "landmarks.json").read_text())["landmarks"], float)
    rgb = read_image(photo)
    found = mouth_audit(_lab(rgb.astype(np.float32) / 255.0), marks, np.ones(rgb.shape[:2], bool))
    return [] if found is None else [found["mouth"]]


def _sheet(path: Path, photo: np.ndarray, tiles: list[np.ndarray]) -> None:
    from faceset.atomic import write_bytes
    from faceset.image.io import encode_image

    h, w = tiles[0].shape[:2]
    s = h / photo.shape[0]
    first = cv2.resize(photo, (max(1, round(photo.shape[1] * s)), h), interpolation=cv2.INTER_AREA)
    row_len = 6
    rows = []
    cells = [first[:, : 2 * w] if first.shape[1] > 2 * w else first] + tiles
    cells = [np.pad(c, ((0, 0), (0, max(0, w - c.shape[1])), (0, 0))) for c in cells]
    for i in range(0, len(cells), row_len):
        row = cells[i : i + row_len]
        width = sum(c.shape[1] for c in row)
        line = np.concatenate(row, 1)
        full = (row_len + 1) * w
        rows.append(np.pad(line, ((0, 0), (0, max(0, full - width)), (0, 0))))
    write_bytes(path, encode_image(np.concatenate(rows, 0), ".png"))


def _mean(values) -> float:
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(values)) if values else float("nan")


def _line(name: str, per: dict) -> str:
    nme = np.median(per["nme"]) if per["nme"] else float("nan")
    m = {k: _mean(v) for k, v in per.items()}
    return (
        f"{name:9s} detected {m['detected']:.2f}  NME med {nme:.3f}"
        f"  identity {m['ratio']:.3f} (frontal {m['ratio_frontal']:.3f},"
        f" at the views' scale {m['ratio_matched']:.3f})"
        f"  skin {m['skin']:.3f} turned {m['skin_turned']:.3f}"
        f"  collar {m['collar']:.3f}  glasses {m['glasses']:.3f}"
        f"  ears dE {m['ears']:.1f}  ghost {m['ghost']:.3f}  backdrop {m['backdrop']:.3f}"
        f"  edge dE {m['edge']:.1f}  mouth {m['mouth']:.3f} (blue {m['mouth_blue']:.3f},"
        f" dark {m['mouth_dark']:.3f}; photo {m['mouth_photo']:.3f})"
    )


def summary(persons: dict) -> dict:
    """Over all images, and mean +- standard deviation of the per-person means."""
    keys = (*VIEW_FIGURES, "ears", "mouth_photo")
    out = {}
    for k in keys:
        pooled = [v for p in persons.values() for v in p[k]]
        means = [_mean(p[k]) for p in persons.values() if p[k]]
        out[k] = {
            "all": _mean(pooled)
            if k != "nme"
            else (float(np.median(pooled)) if pooled else float("nan")),
            "person_mean": _mean(means),
            "person_sd": float(np.std([m for m in means if np.isfinite(m)]))
            if means
            else float("nan"),
            "n": len(pooled),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--fits", type=Path, default=REPO / "bench-out" / "realism" / "fits")
    parser.add_argument("--views", type=int, default=12)
    parser.add_argument("--persons", help="comma-separated person folders (default: all)")
    parser.add_argument("--measure-only", action="store_true", help="measure OUT/dataset as it is")
    parser.add_argument(
        "--expressions",
        help="comma-separated expressions of the spec (default: its default, neutral), e.g."
        " open_mouth,photo for the mouth figure",
    )
    args = parser.parse_args()
    data = shared_dir() / "data" / "photos-dev"
    folders = person_folders(data, args.persons.split(",") if args.persons else None)
    args.out.mkdir(parents=True, exist_ok=True)
    args.fits.mkdir(parents=True, exist_ok=True)
    if not args.measure_only:
        expressions = args.expressions.split(",") if args.expressions else None
        make(args.out, args.fits, folders, args.views, expressions)
    refs = references(args.fits.parent / "references.npz", folders)
    persons = measure(args.out, folders, refs)
    figures = summary(persons)
    for k, f in figures.items():
        spread = f"{f['person_mean']:.3f} +- {f['person_sd']:.3f}"
        print(f"{k:14s} all {f['all']:.3f}  per person {spread}  (n {f['n']})")
    segmenter = "mediapipe selfie" if _selfie() is not None else "none (ghost not measured)"
    (args.out / "realism.json").write_text(
        json.dumps(
            {"persons": persons, "summary": figures, "ghost_segmenter": segmenter},
            indent=1,
            default=float,
        )
    )


if __name__ == "__main__":
    main()

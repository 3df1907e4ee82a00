"""The recognition experiment of sec 5.2.5 / 6.4.2 on a labelled set of real photos.

For each identity the most frontal photo is the single input; faceset makes synthetic
training images from it: **controlled** (the test images' labelled poses or lights, each with
a jitter cluster of 9, Fig 5.17) and **uncontrolled** (as many random views within the same
ranges). The remaining real images are recognised (closed set, nearest neighbour, eigenfaces
and dlib embeddings) with the galleries

    (a) frontal      the input photos only
    (b) uncontrolled inputs + uncontrolled synthetic images
    (c) controlled   inputs + controlled synthetic images
    (d) real         every other real image (leave-one-out: the same-condition upper bound)

and accuracy is counted per pose or light bin. Identity preservation: dlib distance of every
controlled synthetic image to its input photo (fraction under 0.6), and the condition-matched
ratio d(synthetic at p, real at p) / d(input, real at p). Test images never enter a gallery
other than (d)'s, and (d) never holds its own probe.
"""

from __future__ import annotations

import platform
import shutil
from collections import Counter, defaultdict
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from ..dataset.asset import face_frame
from ..dataset.make import make_dataset
from ..dataset.reader import FITS_FOLDER, open_dataset
from ..dataset.spec import DEFAULTS, DatasetSpec
from ..errors import ParameterError
from ..image.io import read_image
from ..image.landmarks import FORMATS as LANDMARK_FORMATS
from ..model.morphable import MorphableModel
from .faces import Face, describe, find_landmarks
from .labels import RealImage, condition_bin, read_labels, split
from .recognition import RECOGNISERS, accuracy_by_bin, leave_one_out, rate

SAME_PERSON = 0.6  # dlib's threshold on its descriptor distance
TRAINING_SETS = ("frontal", "uncontrolled", "controlled", "real")
JITTER = 8  # + the base view: clusters of 9
FITS = 3  # fits of each input photo the synthetic views are drawn from
PROTOCOL_KEYS = ("views", "poses", "random", "jitter")  # the experiment makes the views
TIGHT_MARGIN = 0.1  # a default frame this much (of its side) beyond the photo: a tight crop
UNLIT_AZIMUTH = 90.0  # a lamp this far to the side leaves one cheek without direct light
CHEEK_GAP = 0.1  # of the face's width either side of the nose line: neither cheek
INPUT_LANDMARKS = "input photo's landmarks"  # how a light experiment's test images are aligned


@dataclass
class SyntheticFace:
    identity: str
    kind: str  # controlled / random / jitter
    condition: tuple[float, float]
    face: Face


def _spec_views(factor: str, conditions: list[tuple[float, float]]) -> list[dict]:
    if factor == "pose":
        return [{"yaw": y, "pitch": p} for y, p in conditions]
    return [{"light_azimuth": a, "light_elevation": e} for a, e in conditions]


def _ranges(factor: str, conditions: list[tuple[float, float]]) -> dict:
    c = np.array(conditions)
    lo, hi = c.min(axis=0).tolist(), c.max(axis=0).tolist()
    if factor == "pose":
        return {
            "yaw": [lo[0], hi[0]],
            "pitch": [lo[1], hi[1]],
            "azimuth": [0, 0],
            "elevation": [0, 0],
        }
    return {"yaw": [0, 0], "pitch": [0, 0], "azimuth": [lo[0], hi[0]], "elevation": [lo[1], hi[1]]}


def synthetic_specs(factor: str, conditions: list[tuple[float, float]], base: dict) -> dict:
    """The controlled and uncontrolled dataset specs for these test conditions."""
    controlled = DatasetSpec.parse(
        {
            **base,
            "views": _spec_views(factor, conditions),
            "jitter": {"count": JITTER, "degrees": 3.0},
        }
    )
    count = len(controlled.views())
    random = {"count": count - 1, **_ranges(factor, conditions)}
    lights = {**base.get("lights", {}), "azimuth": 0, "elevation": 0}
    poses = {"yaw": 0, "pitch": 0, "relative": (base.get("poses") or {}).get("relative", False)}
    uncontrolled = DatasetSpec.parse({**base, "poses": poses, "lights": lights, "random": random})
    return {"controlled": controlled, "uncontrolled": uncontrolled}


def _hull_mask(landmarks: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    hull = cv2.convexHull(landmarks.astype(np.float32)).astype(np.int32)
    mask = np.zeros(shape[:2], np.uint8)
    cv2.fillConvexPoly(mask, hull, 1)
    return mask.astype(bool)


def _cheeks(landmarks: np.ndarray, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The landmark hull ``inside`` (a mask) on the two sides of the nose line (landmarks
    27-30), less a band of ``CHEEK_GAP`` of the face's width either side of it."""
    nose = float(landmarks[27:31, 0].mean())
    gap = CHEEK_GAP * float(landmarks[:, 0].max() - landmarks[:, 0].min())
    columns = np.arange(inside.shape[1])[None, :]
    return inside & (columns < nose - gap), inside & (columns > nose + gap)


def _median_share(shares: dict[str, float], method: str) -> dict | None:
    if not shares:
        return None
    return {
        "share": float(np.clip(np.median(list(shares.values())), 0.0, 1.0)),
        "method": method,
        "per_identity": shares,
    }


def _same_frame(
    image: np.ndarray, im: RealImage, photo: np.ndarray, frontal: RealImage
) -> np.ndarray:
    """``image`` (of ``im``), refused unless it has the size of its identity's input photo
    ``photo`` (of ``frontal``): a light experiment holds camera and pose."""
    if image.shape[:2] != photo.shape[:2]:
        (h, w), (fh, fw) = image.shape[:2], photo.shape[:2]
        raise ParameterError(
            f"validate: a light experiment holds camera and pose, but "
            f"{im.path} is {w}x{h} and its input photo {frontal.path.name} "
            f"{fw}x{fh}"
        )
    return image


def ambient_share(splits, ambient: list[RealImage], real: dict[Path, Face]) -> dict | None:
    """The share of the database's light that does not come from the lamp's direction (spec
    ``lights.ambient_share``), measured on its images; each image is read at the input
    photo's landmarks (a light experiment holds camera and pose: Extended Yale B takes all
    lights of a pose at the same pixels). Two measures, the first where the database has it:

    - ``unlit side``: per identity, over its images lit from ``UNLIT_AZIMUTH`` or more to the
      side (one cheek gets no direct light), the median of the darker cheek's mean grey over
      that cheek's in the input photo; the median over identities. That is all the light a
      face's unlit side gets: the room's and the lamp's own, bounced off walls and body.
    - ``ambient-only images``: per identity, the mean grey of its ambient-only images (lamps
      off) over the input photo's inside the landmark hull; the median. The room alone: a
      lower bound (the lamp's bounce is missing), reported as ``room``.

    The unlit side is preferred: with the room's share alone the unlit sides of the synthetic
    faces are black where the real ones show the face (docs/validation.md). A fit of the
    frontal input alone cannot tell
    ambient from frontal directional light (both light every surface facing the camera).
    One scalar of the capture: no identity's appearance reaches a gallery through it."""
    room, unlit = {}, {}
    for identity, (frontal, tests) in splits.items():
        marks = real[frontal.path].landmarks
        photo = _grey(read_image(frontal.path))
        inside = _hull_mask(marks, photo.shape)
        own = [im for im in ambient if im.identity == identity]
        if own and photo[inside].mean() > 0:
            room[identity] = float(
                np.mean(
                    [
                        _same_frame(_grey(read_image(im.path)), im, photo, frontal)[inside].mean()
                        for im in own
                    ]
                )
                / photo[inside].mean()
            )
        cheeks = _cheeks(marks, inside)
        if min(photo[c].mean() if c.any() else 0.0 for c in cheeks) <= 0:
            continue
        ratios = []
        for im in tests:
            if abs(im.light_azimuth) < UNLIT_AZIMUTH:
                continue
            grey = _same_frame(_grey(read_image(im.path)), im, photo, frontal)
            ratios.append(min(grey[c].mean() / photo[c].mean() for c in cheeks))
        if ratios:
            unlit[identity] = float(np.median(ratios))
    measured = _median_share(unlit, "unlit side") or _median_share(room, "ambient-only images")
    if measured is not None:
        measured["room"] = _median_share(room, "ambient-only images")
    return measured


def tight_crops(inputs: list[RealImage], real: dict[Path, Face]) -> bool:
    """Are the input photos tight crops: does the default frame (spec ``framing``, a square
    about the landmarks) reach past most of them by more than ``TIGHT_MARGIN`` of its side?
    Then the synthetic images take each photo's own frame (``framing: photo``): an eye-aligned
    crop of a real tight crop repeats its edge pixels beyond the photo, and a synthetic image
    framed wider shows ears and background there instead (Extended Yale B's 168 x 192 crops)."""
    tight = 0
    for im in inputs:
        h, w = read_image(im.path).shape[:2]
        (cx, cy), (side, _) = face_frame(real[im.path].landmarks, DEFAULTS["framing"], (h, w))
        overshoot = max(side / 2 - cx, cx + side / 2 - w, side / 2 - cy, cy + side / 2 - h)
        tight += overshoot > TIGHT_MARGIN * side
    return tight > len(inputs) / 2


def _grey(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float64)


def real_faces(splits: dict, factor: str, quiet: bool, embed: bool) -> dict[Path, Face]:
    """Every real image's face, input photos and test images.

    Each input photo's landmarks are found (:func:`find_landmarks`), and in a pose
    experiment each test image's too. A light experiment holds camera and pose: a person's
    images are one head in one frame under different lamps (Extended Yale B takes them at the
    same pixels), and its synthetic images are rendered at the input photo's pose in that
    frame. So its test images are aligned on their input photo's landmarks
    (``INPUT_LANDMARKS``), as the synthetic images are on the landmarks rendered there, and
    an image of another size than its input photo is refused. dlib's predictor in a face lit
    from the side guesses the dark half, or no detector finds the face at all, and eigenfaces
    then see the misalignment as a difference of faces in every gallery (docs/validation.md)."""
    images = [(im, frontal) for frontal, tests in splits.values() for im in [frontal, *tests]]
    faces: dict[Path, Face] = {}
    inputs: dict[Path, np.ndarray] = {}
    for im, frontal in tqdm(images, desc="real faces", unit="img", disable=quiet, leave=False):
        rgb = read_image(im.path)
        if im is frontal:
            inputs[im.path] = rgb
        if factor == "light" and im is not frontal:  # the input photo came first
            _same_frame(rgb, im, inputs[frontal.path], frontal)
            marks = faces[frontal.path].landmarks
            faces[im.path] = describe(rgb, marks, INPUT_LANDMARKS, embed=embed)
        else:
            faces[im.path] = describe(rgb, *find_landmarks(rgb, im.box), embed=embed)
    return faces


def synthetic_faces(
    out: Path, factor: str, quiet: bool, embed: bool, kinds: tuple[str, ...] | None = None
) -> list[SyntheticFace]:
    """The faces of the dataset in ``out`` (of the manifest's ``kinds``, all without), each
    aligned on the landmarks rendered with it."""
    dataset = open_dataset(out)
    rows = [r for r in dataset.rows() if kinds is None or r["kind"] in kinds]
    faces = []
    for r in tqdm(
        rows, desc=f"synthetic faces ({out.name})", unit="img", disable=quiet, leave=False
    ):
        rgb = read_image(dataset.image_path(r["file_name"]))
        marks = np.reshape(r["landmarks"], (68, 2))
        condition = (
            (r["yaw"], r["pitch"])
            if factor == "pose"
            else (r["light_azimuth"], r["light_elevation"])
        )
        faces.append(
            SyntheticFace(r["identity"], r["kind"], condition, describe(rgb, marks, embed=embed))
        )
    return faces


def experiment_rendering(
    factor: str,
    base: dict,
    ambient: dict | None = None,
    input_light: tuple[float, float] | None = None,
) -> dict:
    """``base`` (a partial dataset spec) with the rendering options of the experiment, where
    the spec does not set them.

    A light experiment's images keep the camera and the pose and move the lamp: the views are
    rendered at the input photo's pose (``poses.relative``) in front of the photo as it is,
    relit by each view's light (``background: original, relit``: the hair, ears and neck the
    model lacks stay where the real images have them and take the lamp by the normals of the
    rendered outline), cast shadows, with the database's ``ambient`` share
    (:func:`ambient_share`). The input photos' light is known there: the fit keeps the
    labelled direction of their lamp (``input_light``, where all inputs share one) and the
    same ambient share (spec ``fit.light_direction``, ``fit.ambient_share``;
    fitting/appearance.py ``KnownLight``), so that the albedo is the photo divided by the
    shading it was taken under. A pose experiment's images keep the input photo's own light,
    fixed while the head turns (``lights.relative``), in front of the photo meshed on the
    fitted head (``background: original``, dataset/meshing.py): the hair, ears and neck beyond
    the model turn with the rendered head, and the room stays. Both wear the glasses the input
    photo shows (``glasses: worn``, dataset/worn_glasses.py), as the real test images do, and
    both draw their views from ``FITS`` fits of the input (spec ``fits``: one photo leaves the
    shape open, and a single fit's seed moves recognition noticeably; docs/validation.md)."""
    base = dict(base)
    base.setdefault("glasses", "worn")
    base.setdefault("fits", FITS)
    lights = dict(base.get("lights") or {})
    if factor == "light":
        base["poses"] = {"relative": True}
        base.setdefault("background", {"type": "original", "relit": True})
        lights = {"shadows": True, **lights}
        if lights.get("ambient_share") is None and ambient is not None:
            lights["ambient_share"] = ambient["share"]
        fit = dict(base.get("fit") or DEFAULTS["fit"])
        if lights.get("ambient_share") is not None:
            fit.setdefault("ambient_share", lights["ambient_share"])
        if input_light is not None:
            fit.setdefault("light_direction", [float(a) for a in input_light])
        base["fit"] = fit
    else:
        base.setdefault("background", {"type": "original"})
        lights = {"relative": True, **lights}
    base["lights"] = lights
    return base


def run_validation(
    real_dir: str | Path,
    labels: str | Path,
    out: str | Path,
    model: MorphableModel,
    spec: dict | None = None,
    max_yaw: float = 45.0,
    quiet: bool = False,
    recognisers: tuple[str, ...] = tuple(RECOGNISERS),
) -> dict:
    """Run the whole experiment; returns the results (also written as results.json).

    ``recognisers``: those of ``RECOGNISERS`` to run. Without dlib's ("embedding") no
    descriptor is computed and there is no identity preservation: a run to try a change with
    eigenfaces takes a fraction of the time (dlib's descriptors are most of a full run's
    time).

    ``spec``: a partial dataset spec for the synthetic images; the keys that make views
    (``PROTOCOL_KEYS`` and the light grid) are the protocol's and are ignored, the light's
    rendering options (shadows, ambient_share, specular, relative) are kept. Without a
    ``framing`` in ``spec``, tight-cropped inputs are framed by their own photo
    (``tight_crops``)."""
    out = Path(out)
    unknown = [r for r in recognisers if r not in RECOGNISERS]
    if unknown or not recognisers:
        raise ParameterError(
            f"validate: recognisers are {', '.join(RECOGNISERS)} (got "
            f"{', '.join(recognisers) or 'none'})"
        )
    embed = "embedding" in recognisers
    images, factor = read_labels(labels, real_dir)
    splits = split(images, factor, max_yaw=max_yaw)
    base = {"size": 128, **{k: v for k, v in (spec or {}).items() if k not in PROTOCOL_KEYS}}
    base["lights"] = {
        k: v for k, v in (base.get("lights") or {}).items() if k not in ("azimuth", "elevation")
    }
    if factor == "light" and base["lights"].get("relative"):
        raise ParameterError(
            "validate: lights.relative is for pose experiments (a light "
            "experiment's labels are absolute directions)"
        )
    tested = [im for frontal, tests in splits.values() for im in [frontal, *tests]]
    real = real_faces(splits, factor, quiet, embed)
    inputs = out / "inputs"
    inputs.mkdir(parents=True, exist_ok=True)
    for identity, (frontal, _) in splits.items():
        target = inputs / f"{identity}{frontal.path.suffix.lower()}"
        if not target.exists():
            shutil.copyfile(frontal.path, target)
        for suffix in LANDMARK_FORMATS:  # hand-made landmarks travel with their photo
            annotation = frontal.path.with_suffix(suffix)
            if annotation.is_file():
                shutil.copyfile(annotation, target.with_suffix(suffix))
    conditions = sorted({t.condition(factor) for _, tests in splits.values() for t in tests})
    ambient = None
    if factor == "light" and base["lights"].get("ambient_share") is None:
        ambient = ambient_share(splits, [im for im in images if im.ambient_only], real)
    input_lights = {frontal.condition(factor) for frontal, _ in splits.values()}
    input_light = next(iter(input_lights)) if len(input_lights) == 1 else None
    base = experiment_rendering(factor, base, ambient, input_light)
    if "framing" not in base and tight_crops([f for f, _ in splits.values()], real):
        base["framing"] = "photo"
    specs = synthetic_specs(factor, conditions, base)
    for name, s in specs.items():
        fits, target = (out / "synthetic" / n / FITS_FOLDER for n in ("controlled", name))
        if name != "controlled" and fits.is_dir() and not target.exists():
            shutil.copytree(fits, target)  # one fit per identity serves both sets
        make_dataset(inputs, out / "synthetic" / name, s, model, quiet=quiet)
    synthetic = {
        name: synthetic_faces(out / "synthetic" / name, factor, quiet, embed) for name in specs
    }
    found_by = Counter(real[im.path].found_by for im in tested)
    results = {
        "factor": factor,
        "identities": sorted(splits),
        "max_yaw": max_yaw,
        "software": software_versions(),
        "real_faces_found_by": dict(found_by.most_common()),
        "spec": base,
        "ambient": ambient,
        "recognition": {},
        "per_identity": {},
    }
    probes = [t for _, tests in splits.values() for t in tests]
    truth = [p.identity for p in probes]
    bins = [condition_bin(factor, p.condition(factor)) for p in probes]
    inputs_list = [frontal for frontal, _ in splits.values()]
    for rec_name in recognisers:
        recogniser = RECOGNISERS[rec_name]

        def vectors(faces, rec_name=rec_name):
            return np.array([f.grey if rec_name == "eigenfaces" else f.embedding for f in faces])

        probe_x = vectors([real[p.path] for p in probes])
        input_x = vectors([real[f.path] for f in inputs_list])
        input_y = [f.identity for f in inputs_list]
        predictions = {"frontal": recogniser(input_x, input_y, probe_x)}
        for name, key in (("uncontrolled", "uncontrolled"), ("controlled", "controlled")):
            syn = synthetic[key]
            gallery = np.concatenate([input_x, vectors([s.face for s in syn])])
            predictions[name] = recogniser(gallery, input_y + [s.identity for s in syn], probe_x)
        everything = [*inputs_list, *probes]
        all_x = np.concatenate([input_x, probe_x])
        predictions["real"] = leave_one_out(
            recogniser,
            all_x,
            [im.identity for im in everything],
            list(range(len(inputs_list), len(everything))),
        )
        results["recognition"][rec_name] = {
            name: accuracy_by_bin(predictions[name], truth, bins) for name in TRAINING_SETS
        }
        results["per_identity"][rec_name] = {
            name: accuracy_by_bin(predictions[name], truth, truth) for name in TRAINING_SETS
        }
    if embed:
        results["identity"] = identity_preservation(factor, splits, real, synthetic["controlled"])
    controlled = open_dataset(out / "synthetic/controlled")
    results["fidelity"] = {
        identity: controlled.fit(identity).get("fidelity", {}) for identity in splits
    }
    return results


SOFTWARE = (
    "faceset",
    "numpy",
    "scipy",
    "numba",
    "opencv-contrib-python-headless",
    "dlib-bin",
    "scikit-learn",
    "scikit-image",
)  # what the figures depend on


def software_versions() -> dict[str, str]:
    """The Python and package versions a run used. The figures depend on them: the fits are
    seeded, but a different OpenCV (the diffused photo, GrabCut) can send the Differential
    Evolution down another path and a fit apart at the input view (docs/validation.md)."""
    out = {"python": platform.python_version()}
    for name in SOFTWARE:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def identity_preservation(factor, splits, real: dict[Path, Face], synthetic) -> dict:
    """The fraction of controlled synthetic images within dlib's same-person distance of
    their input photo, per bin; the same fraction of the real test images (the reference: a
    synthetic view can hardly be expected to stay closer to the input photo than the person's
    own photos under that condition do); and the condition-matched distance ratio per bin."""
    inputs = {identity: real[frontal.path].embedding for identity, (frontal, _) in splits.items()}
    within: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    base_view = {}
    for s in synthetic:
        d = float(np.linalg.norm(s.face.embedding - inputs[s.identity]))
        for key in ("overall", condition_bin(factor, s.condition)):
            within[key][0] += int(d < SAME_PERSON)
            within[key][1] += 1
        if s.kind == "controlled":
            base_view[(s.identity, tuple(round(c, 3) for c in s.condition))] = s.face.embedding
    ratios: dict[str, list[float]] = defaultdict(list)
    real_within: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for identity, (_, tests) in splits.items():
        for t in tests:
            photo = real[t.path].embedding
            d_input = float(np.linalg.norm(inputs[identity] - photo))
            b = condition_bin(factor, t.condition(factor))
            for k in ("overall", b):
                real_within[k][0] += int(d_input < SAME_PERSON)
                real_within[k][1] += 1
            key = (identity, tuple(round(c, 3) for c in t.condition(factor)))
            if key not in base_view:
                continue
            d_synthetic = float(np.linalg.norm(base_view[key] - photo))
            if d_input > 1e-9:
                ratios[b].append(d_synthetic / d_input)
                ratios["overall"].append(d_synthetic / d_input)
    return {
        "within_same_person": {k: [v[0], v[1], rate(v)] for k, v in within.items()},
        "real_within_same_person": {k: [v[0], v[1], rate(v)] for k, v in real_within.items()},
        "matched_ratio": {k: [float(np.mean(v)), len(v)] for k, v in ratios.items()},
    }

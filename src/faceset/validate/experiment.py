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
import sys
from collections import Counter, defaultdict
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from ..dataset.make import make_dataset
from ..dataset.reader import FITS_FOLDER, open_dataset
from ..dataset.spec import AUTO, DEFAULTS, DatasetSpec
from ..errors import FacesetError, ParameterError
from ..image.io import read_image
from ..image.landmarks import FORMATS as LANDMARK_FORMATS
from ..model.morphable import MorphableModel
from .faces import Face, describe, find_landmarks
from .labels import RealImage, condition_bin, read_labels, split
from .pose_estimator import downstream_pose
from .recognition import RECOGNISERS, accuracy_by_bin, leave_one_out, rate

SAME_PERSON = 0.6  # dlib's threshold on its descriptor distance
TRAINING_SETS = ("frontal", "uncontrolled", "controlled", "real")
JITTER = 8  # + the base view: clusters of 9
DRAWS = 3  # independent draws of the fits and views every figure is the mean of
MAX_DRAWS = 10
PROTOCOL_KEYS = ("views", "poses", "random", "jitter")  # the experiment makes the views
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
    if factor == "pose":  # lit as photographed
        return {"yaw": [lo[0], hi[0]], "pitch": [lo[1], hi[1]], "azimuth": None, "elevation": None}
    return {"yaw": [0, 0], "pitch": [0, 0], "azimuth": [lo[0], hi[0]], "elevation": [lo[1], hi[1]]}


def synthetic_specs(factor: str, conditions: list[tuple[float, float]], base: dict) -> dict:
    """The controlled and uncontrolled dataset specs for these test conditions: a pose
    experiment's views give no light (lit as photographed, the default), a light
    experiment's no pose beyond the protocol's (``base`` holds ``poses.relative``)."""
    controlled = DatasetSpec.parse(
        {
            **base,
            "views": _spec_views(factor, conditions),
            "jitter": {"count": JITTER, "degrees": 3.0},
        }
    )
    count = len(controlled.views())
    random = {"count": count - 1, **_ranges(factor, conditions)}
    lit = 0 if factor == "light" else None  # the grid's one view: frontal, or as photographed
    lights = {**base.get("lights", {}), "azimuth": lit, "elevation": lit}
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


def other_frame(image: np.ndarray, im: RealImage, photo: np.ndarray, frontal: RealImage):
    """Why ``image`` (of ``im``) cannot be read in its input photo's frame (``photo``, of
    ``frontal``), or None: a light experiment holds camera and pose, so an image of another
    size (an ambient image beside the crops, a stray file) is not one of its images."""
    if image.shape[:2] == photo.shape[:2]:
        return None
    (h, w), (fh, fw) = image.shape[:2], photo.shape[:2]
    return (
        f"{im.path.name}: {w}x{h}, not its input photo {frontal.path.name}'s {fw}x{fh} (a light "
        "experiment holds camera and pose)"
    )


def ambient_share(
    splits, ambient: list[RealImage], real: dict[Path, Face], skipped: list[str] | None = None
) -> dict | None:
    """The share of the database's light that does not come from the lamp's direction (spec
    ``lights.ambient_share``), measured on its images: a statistic of test images, so only the
    labelled ``database-ambient`` variant uses it. Each image is read at the input photo's
    landmarks (a light experiment holds camera and pose); one of another size is left out and
    noted in ``skipped``. Two measures, the first where the database has it:

    - ``unlit side``: per identity, over its images lit from ``UNLIT_AZIMUTH`` or more to the
      side (one cheek gets no direct light), the median of the darker cheek's mean grey over
      that cheek's in the input photo; the median over identities. That is all the light a
      face's unlit side gets: the room's and the lamp's own, bounced off walls and body.
    - ``ambient-only images``: per identity, the mean grey of its ambient-only images (lamps
      off) over the input photo's inside the landmark hull; the median. The room alone: a
      lower bound (the lamp's bounce is missing), reported as ``room``."""
    skipped = [] if skipped is None else skipped
    room, unlit = {}, {}
    for identity, (frontal, tests) in splits.items():
        marks = real[frontal.path].landmarks
        photo = _grey(read_image(frontal.path))
        inside = _hull_mask(marks, photo.shape)

        def in_frame(im, photo=photo, frontal=frontal):
            grey = _grey(read_image(im.path))
            why = other_frame(grey, im, photo, frontal)
            if why is not None:
                skipped.append(why)
                return None
            return grey

        own = [
            g for g in (in_frame(im) for im in ambient if im.identity == identity) if g is not None
        ]
        if own and photo[inside].mean() > 0:
            room[identity] = float(np.mean([g[inside].mean() for g in own]) / photo[inside].mean())
        cheeks = _cheeks(marks, inside)
        if min(photo[c].mean() if c.any() else 0.0 for c in cheeks) <= 0:
            continue
        ratios = []
        for im in tests:
            if abs(im.light_azimuth) < UNLIT_AZIMUTH:
                continue
            grey = in_frame(im)
            if grey is not None:
                ratios.append(min(grey[c].mean() / photo[c].mean() for c in cheeks))
        if ratios:
            unlit[identity] = float(np.median(ratios))
    measured = _median_share(unlit, "unlit side") or _median_share(room, "ambient-only images")
    if measured is not None:
        measured["room"] = _median_share(room, "ambient-only images")
    return measured


def _grey(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float64)


def real_faces(
    splits: dict, factor: str, quiet: bool, embed: bool
) -> tuple[dict[Path, Face], list[str]]:
    """Every real image's face, input photos and test images, and a note for each image left
    out (unreadable, or in a light experiment of another size than its input photo; an input
    photo left out takes its identity's test images with it).

    Each input photo's landmarks are found (:func:`find_landmarks`), and in a pose
    experiment each test image's too. A light experiment holds camera and pose: a person's
    images are one head in one frame under different lamps (Extended Yale B takes them at the
    same pixels), and its synthetic images are rendered at the input photo's pose in that
    frame. So its test images are aligned on their input photo's landmarks
    (``INPUT_LANDMARKS``), as the synthetic images are on the landmarks rendered there: dlib's
    predictor in a face lit from the side guesses the dark half, and eigenfaces then see the
    misalignment as a difference of faces in every gallery (docs/validation.md)."""
    images = [(im, frontal) for frontal, tests in splits.values() for im in [frontal, *tests]]
    faces: dict[Path, Face] = {}
    inputs: dict[Path, np.ndarray] = {}
    skipped: list[str] = []
    for im, frontal in tqdm(images, desc="real faces", unit="img", disable=quiet, leave=False):
        if im is not frontal and frontal.path not in faces:
            continue  # its input photo was left out
        try:
            rgb = read_image(im.path)
        except FacesetError as exc:
            skipped.append(f"{im.path.name}: {exc}")
            continue
        if im is frontal:
            inputs[im.path] = rgb
        if factor == "light" and im is not frontal:  # the input photo came first
            why = other_frame(rgb, im, inputs[frontal.path], frontal)
            if why is not None:
                skipped.append(why)
                continue
            marks = faces[frontal.path].landmarks
            faces[im.path] = describe(rgb, marks, INPUT_LANDMARKS, embed=embed)
        else:
            faces[im.path] = describe(rgb, *find_landmarks(rgb, im.box), embed=embed)
    for note in skipped:
        if not quiet:
            print(f"faceset: validate: skipped {note}", file=sys.stderr)
    return faces, skipped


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


PROTOCOL_REASONS = {
    "views": "the protocol: the test images' distinct conditions",
    "jitter": "the protocol: a cluster of 1 + 8 within +-3 degrees about each condition (Fig 5.17)",
    "random": "the protocol: the uncontrolled set, as many random views within the test "
    "conditions' ranges",
    "poses": "the protocol: a light experiment's test images keep the input photo's pose",
    "lights": "the protocol: the uncontrolled set's lights",
    "seed": "the draw: the view seed",
    "fit.seed": "the draw: the first fit seed (fits seed .. seed + fits - 1)",
}
VARIANTS = {
    "input-light": "the fit is told the input photos' labelled lamp (spec fit.light_direction)",
    "database-ambient": "the ambient share measured on the database's own side-lit and "
    "ambient-only images (spec lights.ambient_share, fit.ambient_share): a statistic of test "
    "images",
}


def experiment_rendering(
    factor: str,
    base: dict,
    ambient: dict | None = None,
    input_light: tuple[float, float] | None = None,
) -> dict:
    """``base`` (a partial dataset spec: the product defaults plus what the user gave) with
    what the protocol fixes, and what a labelled ``variant`` reads beyond the input photo.

    The protocol fixes only the test conditions: the poses or lights of the views
    (:func:`synthetic_specs`), and in a light experiment the pose, the input photo's
    (``poses.relative``), since the database's images keep it. Everything else is the
    default of ``faceset make`` (docs/dataset.md): lit as photographed where no light is given,
    cast shadows and the photo's frame relit under a given light, the photo's own frame for a
    tight crop, the glasses as the photo shows them, several fits.

    Two variants read more than the input photo and the labelled conditions, and are reported
    as such, never as the headline: ``input_light`` (the input photos' labelled lamp, told
    the fit: spec ``fit.light_direction``) and ``ambient`` (the database's ambient share,
    :func:`ambient_share`, measured on its test images: spec ``lights.ambient_share`` and
    ``fit.ambient_share``)."""
    base = dict(base)
    lights = dict(base.get("lights") or {})
    if factor == "light":
        base["poses"] = {**(base.get("poses") or {}), "relative": True}
        fit = dict(base.get("fit") or DEFAULTS["fit"])
        if lights.get("ambient_share", AUTO) in (None, AUTO) and ambient is not None:
            lights["ambient_share"] = ambient["share"]
        if ambient is not None and lights.get("ambient_share", AUTO) not in (None, AUTO):
            fit.setdefault("ambient_share", lights["ambient_share"])
        if input_light is not None:
            fit.setdefault("light_direction", [float(a) for a in input_light])
        if fit != (base.get("fit") or DEFAULTS["fit"]):
            base["fit"] = fit
    if lights:
        base["lights"] = lights
    return base


def draw_spec(base: dict, draw: int) -> dict:
    """``base`` for draw ``draw``: view seed ``seed + draw``, fit seeds ``fit.seed + draw *
    fits`` onward, so that no two draws share a fit or a view sample."""
    spec = DatasetSpec.parse(base).data
    fit = dict(spec["fit"])
    fit["seed"] = int(fit.get("seed", 0)) + draw * spec["fits"]
    return {**base, "seed": spec["seed"] + draw, "fit": fit}


def spec_changes(spec: dict, given: dict) -> list[tuple[str, object, str]]:
    """Every value of the complete dataset ``spec`` that differs from the defaults of
    ``faceset make``: (key, value, why), why the protocol's reason, the draw's, or "--spec"
    for what ``given`` (the user's partial spec) set."""
    out = []

    def walk(value, default, key, given_here):
        if isinstance(default, dict) and isinstance(value, dict) and key not in ("views",):
            for k in value:
                walk(
                    value[k],
                    default.get(k),
                    f"{key}.{k}" if key else k,
                    given_here.get(k, _ABSENT) if isinstance(given_here, dict) else _ABSENT,
                )
            return
        if value == default:
            return
        if given_here is not _ABSENT and given_here == value:
            why = "--spec"
        else:
            why = PROTOCOL_REASONS.get(key) or PROTOCOL_REASONS.get(key.split(".")[0], "")
        shown = f"{len(value)} rows" if key == "views" else value
        out.append((key, shown, why or "the experiment"))

    walk(spec, DEFAULTS, "", given)
    return out


_ABSENT = object()


def _subset(identities, splits: dict) -> dict:
    return {k: v for k, v in splits.items() if k in identities}


def halves(identities: list[str]) -> dict[str, list[str]]:
    """The development identities split in two (sorted, alternately): settings chosen on
    one half are reported on the other. Empty where a half would hold fewer than two."""
    ordered = sorted(identities)
    a, b = ordered[0::2], ordered[1::2]
    return {"A": a, "B": b} if min(len(a), len(b)) >= 2 else {}


def run_validation(
    real_dir: str | Path,
    labels: str | Path,
    out: str | Path,
    model: MorphableModel,
    spec: dict | None = None,
    max_yaw: float = 45.0,
    quiet: bool = False,
    recognisers: tuple[str, ...] = tuple(RECOGNISERS),
    draws: int = DRAWS,
    variants: tuple[str, ...] = (),
    first_draw: int = 0,
) -> dict:
    """Run the whole experiment ``draws`` times; returns the results (also written as
    results.json): each draw's, and their mean and spread.

    A draw is one independent sample of what the single photo leaves open: its own fits (fit
    seeds, :func:`draw_spec`) and its own views (view seed): the same real images, their own
    synthetic images in ``out/draw<k>``. Every figure is reported as the mean over the draws
    with their spread (report.py), for all identities and for each of the two
    :func:`halves`. ``first_draw``: the draws are ``first_draw`` .. ``first_draw + draws - 1``
    (runs of different draws in parallel, joined by :func:`join_runs`).

    ``recognisers``: those of ``RECOGNISERS`` to run. Without dlib's ("embedding") no
    descriptor is computed and there is no identity preservation: a run to try a change with
    eigenfaces takes a fraction of the time.

    ``spec``: a partial dataset spec for the synthetic images; the keys that make views
    (``PROTOCOL_KEYS`` and the light grid) are the protocol's and are ignored; the rest is kept
    over the defaults of ``faceset make`` (the report lists every value that differs from them,
    and why). ``variants``: of ``VARIANTS``, labelled runs that read more than the input
    photos and the labelled conditions."""
    out = Path(out)
    unknown = [r for r in recognisers if r not in RECOGNISERS]
    if unknown or not recognisers:
        raise ParameterError(
            f"validate: recognisers are {', '.join(RECOGNISERS)} (got "
            f"{', '.join(recognisers) or 'none'})"
        )
    if not (draws >= 1 and first_draw >= 0 and first_draw + draws <= MAX_DRAWS):
        raise ParameterError(
            f"validate: draws {first_draw} .. {first_draw + draws - 1} are not within "
            f"0 .. {MAX_DRAWS - 1}"
        )
    odd = [v for v in variants if v not in VARIANTS]
    if odd:
        raise ParameterError(f"validate: variants are {', '.join(VARIANTS)} (got {odd[0]})")
    embed = "embedding" in recognisers
    images, factor = read_labels(labels, real_dir)
    given = {k: v for k, v in (spec or {}).items() if k not in PROTOCOL_KEYS}
    given_lights = {
        k: v for k, v in (given.get("lights") or {}).items() if k not in ("azimuth", "elevation")
    }
    if given_lights:
        given["lights"] = given_lights
    else:
        given.pop("lights", None)
    if factor == "light" and given_lights.get("relative"):
        raise ParameterError(
            "validate: lights.relative is for pose experiments (a light "
            "experiment's labels are absolute directions)"
        )
    DatasetSpec.parse(given)  # refused before any work
    splits = split(images, factor, max_yaw=max_yaw)
    real, skipped = real_faces(splits, factor, quiet, embed)
    splits = {
        identity: (frontal, [t for t in tests if t.path in real])
        for identity, (frontal, tests) in splits.items()
        if frontal.path in real
    }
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
    if "database-ambient" in variants and factor == "light":
        ambient = ambient_share(splits, [im for im in images if im.ambient_only], real, skipped)
    input_light = None
    if "input-light" in variants and factor == "light":
        input_lights = {frontal.condition(factor) for frontal, _ in splits.values()}
        input_light = next(iter(input_lights)) if len(input_lights) == 1 else None
    base = experiment_rendering(factor, given, ambient, input_light)
    tested = [im for frontal, tests in splits.values() for im in [frontal, *tests]]
    found_by = Counter(real[im.path].found_by for im in tested)
    parts = {"all": sorted(splits), **halves(list(splits))}
    results = {
        "factor": factor,
        "identities": sorted(splits),
        "halves": {k: v for k, v in parts.items() if k != "all"},
        "max_yaw": max_yaw,
        "software": software_versions(),
        "real_faces_found_by": dict(found_by.most_common()),
        "skipped": skipped,
        "variants": {v: VARIANTS[v] for v in variants},
        "spec": base,
        "ambient": ambient,
        "draws": [],
    }
    for draw in range(first_draw, first_draw + draws):
        drawn = draw_spec(base, draw)
        specs = synthetic_specs(factor, conditions, drawn)
        where = out / f"draw{draw}"
        for name, s in specs.items():
            fits = where / "synthetic/controlled" / FITS_FOLDER
            target = where / "synthetic" / name / FITS_FOLDER
            if name != "controlled" and fits.is_dir() and not target.exists():
                shutil.copytree(fits, target)  # one fit per identity serves both sets
            make_dataset(inputs, where / "synthetic" / name, s, model, quiet=quiet)
        synthetic = {
            name: synthetic_faces(where / "synthetic" / name, factor, quiet, embed)
            for name in specs
        }
        result = {
            "folder": where.name,
            "seed": specs["controlled"].data["seed"],
            "fit_seeds": fit_seeds(specs["controlled"]),
            "parts": {},
        }
        for part, identities in parts.items():
            result["parts"][part] = recognition(
                factor, _subset(identities, splits), real, synthetic, recognisers
            )
        if embed:
            result["identity"] = identity_preservation(
                factor, splits, real, synthetic["controlled"]
            )
        if factor == "pose":
            result["pose_estimator"] = downstream_pose(
                splits, real, where / "synthetic/controlled", quiet
            )
        controlled = open_dataset(where / "synthetic/controlled")
        result["fidelity"] = {
            identity: controlled.fit(identity).get("fidelity", {}) for identity in splits
        }
        results["draws"].append(result)
    results["changes"] = spec_changes(
        synthetic_specs(factor, conditions, draw_spec(base, 0))["controlled"].data, given
    )
    results["summary"] = summarise(results["draws"])
    return results


def join_runs(runs: list[dict]) -> dict:
    """The results of runs of the same experiment (the same real images, spec and variants)
    that made different draws, as one run of all their draws."""
    first = runs[0]
    for other in runs[1:]:
        for key in ("factor", "identities", "spec", "variants", "real_faces_found_by"):
            if other[key] != first[key]:
                raise ParameterError(f"validate: the runs differ in {key}: not one experiment")
    draws = sorted((d for r in runs for d in r["draws"]), key=lambda d: d["seed"])
    if len({d["folder"] for d in draws}) != len(draws):
        raise ParameterError("validate: the runs share a draw: not independent draws")
    return {**first, "draws": draws, "summary": summarise(draws)}


def fit_seeds(spec: DatasetSpec) -> list[int]:
    """The Differential Evolution seeds of a spec's ``fits`` fits (dataset/make.py)."""
    first = int(spec.data["fit"].get("seed", 0))
    return [first + k for k in range(spec.data["fits"])]


def recognition(factor: str, splits: dict, real: dict, synthetic: dict, recognisers) -> dict:
    """Accuracy per bin and per identity of each training set, for each recogniser, with the
    identities of ``splits`` alone (their inputs, probes and synthetic images)."""
    probes = [t for _, tests in splits.values() for t in tests]
    truth = [p.identity for p in probes]
    bins = [condition_bin(factor, p.condition(factor)) for p in probes]
    inputs_list = [frontal for frontal, _ in splits.values()]
    out = {"recognition": {}, "per_identity": {}}
    for rec_name in recognisers:
        recogniser = RECOGNISERS[rec_name]

        def vectors(faces, rec_name=rec_name):
            return np.array([f.grey if rec_name == "eigenfaces" else f.embedding for f in faces])

        probe_x = vectors([real[p.path] for p in probes])
        input_x = vectors([real[f.path] for f in inputs_list])
        input_y = [f.identity for f in inputs_list]
        predictions = {"frontal": recogniser(input_x, input_y, probe_x)}
        for name in ("uncontrolled", "controlled"):
            syn = [s for s in synthetic[name] if s.identity in splits]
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
        out["recognition"][rec_name] = {
            name: accuracy_by_bin(predictions[name], truth, bins) for name in TRAINING_SETS
        }
        out["per_identity"][rec_name] = {
            name: accuracy_by_bin(predictions[name], truth, truth) for name in TRAINING_SETS
        }
    return out


def gap_closed(table: dict, key: str) -> float:
    """(c - a) / (d - a) for one bin: the share of the gap to real training that the
    controlled synthetic images close."""
    a, c, d = (rate(table[s][key]) for s in ("frontal", "controlled", "real"))
    return (c - a) / (d - a) if d - a > 1e-9 else float("nan")


def mean_spread(values: list[float]) -> list[float]:
    """[mean, spread, n]: the spread is the sample standard deviation over the draws (0 for
    one draw)."""
    v = np.asarray(values, float)
    spread = float(np.std(v, ddof=1)) if len(v) > 1 else 0.0
    return [float(np.mean(v)), spread, len(v)]


def summarise(draws: list[dict]) -> dict:
    """The mean and spread over the draws of every rate: per part (all, A, B), recogniser,
    training set and bin, the gap closed per bin, the identity preservation and the pose
    estimator's MAE."""
    out: dict = {"parts": {}}
    for part in draws[0]["parts"]:
        tables = [d["parts"][part]["recognition"] for d in draws]
        out["parts"][part] = {}
        for rec in tables[0]:
            keys = list(tables[0][rec]["frontal"])
            entry = {
                name: {k: mean_spread([rate(t[rec][name][k]) for t in tables]) for k in keys}
                for name in TRAINING_SETS
            }
            entry["gap_closed"] = {
                k: mean_spread([gap_closed(t[rec], k) for t in tables]) for k in keys
            }
            entry["probes"] = {k: tables[0][rec]["frontal"][k][1] for k in keys}
            out["parts"][part][rec] = entry
    if "identity" in draws[0]:
        within = [d["identity"]["within_same_person"] for d in draws]
        out["identity_within"] = {k: mean_spread([w[k][2] for w in within]) for k in within[0]}
    if "pose_estimator" in draws[0]:
        maes = [
            {**d["pose_estimator"]["mae"], "S/R": d["pose_estimator"]["ratio_s_over_r"]}
            for d in draws
        ]
        out["pose_estimator"] = {k: mean_spread([m[k] for m in maes]) for k in maes[0]}
        if all("bias_by_yaw" in d["pose_estimator"] for d in draws):
            biases = [d["pose_estimator"]["bias_by_yaw"] for d in draws]
            out["pose_estimator_bias"] = {
                name: {y: mean_spread([b[name][y] for b in biases]) for y in biases[0][name]}
                for name in biases[0]
            }
    return out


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

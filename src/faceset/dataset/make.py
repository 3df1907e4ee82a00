"""``faceset make``: photos in, a labelled dataset out (the main job).

1. find the identities of the input (inputs.py);
2. fit each one's photo, or reuse the fit a previous run left in ``OUT/fits/<identity>``
   (several photos of one person: the most frontal, judged by a quick landmark fit of each),
   and turn it into a face asset (asset.py); with spec ``fits`` n > 1, n fits from the
   Differential Evolution seeds ``fit.seed`` + 0 .. n - 1 (the others in
   ``OUT/fits/<identity>/fit<k>``): one photo leaves the 3D shape open, and fits that explain
   it within a few percent of each other's image error differ in the cheeks and the nose, so
   the views sample them (view i from fit i mod n; the labels' ``fit`` column); a fit
   folder ``faceset fit`` wrote for the photo (``--fit DIR``) stands for fit 0; the fits of a
   photo run side by side in min(workers, n) processes (fit_processes.py; ``--workers 1``:
   one after the other here), with the same files;
3. split each identity's views (spec.py, views.py) into chunks (per fit), skip the finished
   ones and render the rest on an engine (engines.py, chunk.py), writing each chunk as it
   arrives (writer.py);
4. write the manifest, the metadata, views.png and the contact sheets.

Ctrl-C (or a kill) loses at most the chunks in flight; the same command resumes.
"""

from __future__ import annotations

import functools
import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from tqdm import tqdm

from ..errors import FacesetError
from ..model.morphable import MorphableModel
from ..reconstruct import store
from .asset import ASSET_FILE, FaceAsset
from .background import folder_images
from .card import write_card
from .chunk import RenderSettings
from .engines import Task, asset_key, run
from .inputs import Identity, find_identities
from .plot import plot_views, write_contact_sheets
from .reader import fit_folder, open_dataset
from .spec import DatasetSpec
from .views import View
from .writer import DatasetWriter, check_folder_size

CHUNK_SIZE = 64  # views per task; fixed, so that every engine and worker count agree


@dataclass
class MakeReport:
    out: Path
    identities: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # "identity: reason"
    images: int = 0
    rendered: int = 0
    seconds: float = 0.0
    render_seconds: float = 0.0  # rendering, encoding and writing (no fitting, no plots)


def _note(message: str, quiet: bool) -> None:
    if not quiet:
        print(f"faceset: {message}", file=sys.stderr)


def sidecar_landmarks(photo: Path) -> tuple:
    """Hand-made landmarks beside a photo (``photo.pts``, ``.json`` or ``.csv`` with the same
    stem), as the dissertation annotated its inputs, and their markup
    (image.landmarks.read_marked_landmarks); (None, "file") without."""
    from ..image.landmarks import FORMATS, read_marked_landmarks

    for suffix in FORMATS:
        candidate = photo.with_suffix(suffix)
        if candidate.is_file():
            return read_marked_landmarks(candidate)
    return None, "file"


def _observe(photo_path: Path, options):
    """The photo's observation: its hand-made landmarks where it has them."""
    from ..reconstruct import observe_with

    marks, markup = sidecar_landmarks(photo_path)
    return observe_with(photo_path, options, marks, markup)


def _quick_pose(model: MorphableModel, photo_path: Path, options) -> float:
    """Squared distance from frontal (degrees^2) of a landmark-only fit of one photo."""
    from ..reconstruct import fit

    quick = options.__class__(**{**asdict(options), "optimizer": "lm"})
    pose = fit(_observe(photo_path, options), model, quick).pose
    return pose.yaw**2 + pose.pitch**2


def choose_photo(model, identity: Identity, options, quiet: bool) -> Path:
    """The most frontal photo of an identity with several."""
    if len(identity.photos) == 1:
        return identity.photos[0]
    scores = {}
    for photo in identity.photos:
        try:
            scores[photo] = _quick_pose(model, photo, options)
        except FacesetError as exc:
            _note(f"{identity.name}: {photo.name} not used: {exc}", quiet)
    if not scores:
        raise FacesetError(f"no usable photo of {identity.name}")
    best = min(scores, key=scores.get)
    _note(f"{identity.name}: using {best.name}, the most frontal of {len(identity.photos)}", quiet)
    return best


@dataclass(frozen=True)
class FitJob:
    """One fit of an identity to make: its index (the seed's offset), folder and make key,
    whether it is fitted (else its saved fit is textured and baked again) and the fit folder
    given for it (fit 0 only)."""

    fit: int
    fit_dir: Path
    key: dict
    refit: bool
    given: Path | None = None


def fit_processes(workers: int | None, fits: int) -> int:
    """How many processes fit an identity's ``fits``: ``workers`` (None: every CPU), at most
    one a fit; ``--workers 1`` keeps it to this process."""
    return max(1, min(workers or os.cpu_count() or 1, fits))


def prepare_assets(
    model: MorphableModel,
    identity: Identity,
    spec: DatasetSpec,
    out: Path,
    blendshapes: list[str],
    quiet: bool,
    photographed: bool = False,
    given: Path | None = None,
    steps=None,
    processes: int = 1,
) -> tuple[list[Path], bool]:
    """Fit one identity spec ``fits`` times (the k-th with the fit options' seed + k), or
    reuse those fits, and return their face assets' paths and whether any asset was made
    (rather than reused). The photo (the most frontal of several) is chosen once, and only if
    an asset is missing. ``photographed``: the assets keep the fitted expression (a spec with
    expression ``photo``). ``given``: a fit folder of the photo (store.check_reuse) that is
    fit 0, textured and baked here, its key the given fit's digest instead of the spec's fit
    settings. ``steps(step, stage)`` hears of this process's fits' progress
    (progress.PhotoProgress). ``processes`` > 1: the fits to make are spread over that many
    processes once the photo is observed (fit_processes.py), with the same files."""
    paths, jobs = [], []
    for fit in range(spec.data["fits"]):
        fit_dir = fit_folder(out, identity.name, fit)
        reused = given if fit == 0 else None
        key = store.make_key(
            identity.photos,
            model.name,
            {"given": store.fit_digest(reused)} if reused else spec.data["fit"],
            spec.data["framing"],
            blendshapes,
            restart=fit,
            photographed=photographed,
        )
        todo = store.state(fit_dir, key)
        if todo != "current":
            jobs.append(FitJob(fit, fit_dir, key, refit=todo == "fit", given=reused))
        paths.append(fit_dir / ASSET_FILE)
    if not jobs:
        return paths, False
    photo_path = choose_photo(model, identity, spec.fit_options()[0], quiet)
    make = functools.partial(
        _make_fit, model, identity, spec, photo_path, blendshapes, quiet, photographed
    )
    processes = min(processes, len(jobs))
    if processes == 1:
        shared = None
        for job in jobs:
            shared = make(job, shared, steps=steps) or shared
        return paths, True
    from ..fitting import plausibility
    from ..progress import PhotoProgress
    from ..reconstruct import SharedWork
    from .fit_processes import spread

    shared = None
    if any(job.refit and job.given is None for job in jobs):
        with PhotoProgress(quiet, identity.name, ("detecting",), report=steps) as progress:
            progress.step("detecting")
            shared = SharedWork(_observe(photo_path, spec.fit_options()[0]))
    spread(
        jobs,
        processes,
        own=functools.partial(make, steps=steps),
        helper=functools.partial(make, bars=False, implausible=plausibility.is_allowed()),
        shared=shared,
        describe=lambda job: f"fit {job.fit} of {identity.name}",
    )
    return paths, True


def _make_fit(
    model: MorphableModel,
    identity: Identity,
    spec: DatasetSpec,
    photo_path: Path,
    blendshapes: list[str],
    quiet: bool,
    photographed: bool,
    job: FitJob,
    shared=None,
    steps=None,
    bars: bool = True,
    implausible: bool | None = None,
):
    """Make one fit's folder (:func:`_fit_asset`) and then its key, which marks it done, on
    one BLAS thread (as the fit itself runs, reconstruct.fit): the texture and the face asset
    then have the same arithmetic in whichever process the job runs (fit_processes.py).
    ``bars`` False: no progress bar (a helper process's); ``implausible``: whether an
    implausible fit is allowed, where not this process's own setting (plausibility.allowed).
    Returns the shared work for the next fit of the photo, or None."""
    from threadpoolctl import threadpool_limits

    from ..fitting import plausibility

    allowed = plausibility.is_allowed() if implausible is None else implausible
    with plausibility.allowed(allowed), threadpool_limits(1, user_api="blas"):
        shared = _fit_asset(
            model,
            identity,
            spec,
            photo_path,
            job.fit,
            job.fit_dir,
            blendshapes,
            quiet,
            photographed,
            refit=job.refit,
            given=job.given,
            steps=steps,
            shared=shared,
            bars=bars,
        )
    store.write_key(job.fit_dir, job.key)
    return shared


def _fit_asset(
    model: MorphableModel,
    identity: Identity,
    spec: DatasetSpec,
    photo_path: Path,
    fit: int,
    fit_dir: Path,
    blendshapes: list[str],
    quiet: bool,
    photographed: bool = False,
    refit: bool = True,
    given: Path | None = None,
    steps=None,
    shared=None,
    bars: bool = True,
):
    """Fit ``photo_path`` with the fit options' seed + ``fit`` (or read the fit folder
    ``given``, or, without ``refit``, the fit ``fit_dir`` holds) and write the fit, its texture
    and its face asset into ``fit_dir``. ``shared``: the photo's observation (its box and
    landmarks do not depend on the seed) and the work on it (reconstruct/shared.py) from an
    earlier fit of it, else made here. ``bars`` False: the notes but no progress bar. Returns
    that shared work (None when nothing was fitted), for the next fit of the photo."""
    from .. import reconstruct as rc
    from ..fitting import plausibility
    from ..progress import PhotoProgress

    options, method, texture_size = spec.fit_options()
    options = replace(options, seed=options.seed + fit)
    progress = PhotoProgress(quiet or not bars, identity.name, report=steps)
    if refit and given is not None:
        result = rc.store.load(given, model, rc.read_photo(photo_path))
        plausibility.enforce(result.observation.photo, result.fit, f"the fit in {given}")
    elif refit:
        progress.step("fitting")
        if shared is None:
            shared = rc.SharedWork(_observe(photo_path, options))
        result = rc.fit(
            shared.observation, model, options, progress=progress.fit_step, shared=shared
        )
        for message in result.messages:
            _note(f"{identity.name}: {message}", quiet)
        plausibility.enforce(
            result.observation.photo, result.fit, f"{identity.name}: the fit of {photo_path.name}"
        )
    else:
        result = rc.store.load(fit_dir, model, rc.read_photo(photo_path))
    progress.step("texture")
    result = rc.texture(result, size=texture_size, method=method)
    notes = (
        rc.glasses_note(result, photo_path.name, worn=spec.data["glasses"] == "worn"),
        rc.not_modelled_note(result, photo_path.name),
    )
    for note in notes:
        if note and not fit:
            _note(f"{identity.name}: {note}", quiet)
    progress.step("writing")
    result = rc.bake(
        result,
        identity=identity.name,
        source=photo_path.name,
        blendshapes=blendshapes,
        framing=spec.data["framing"],
        fit=fit,
        photographed=photographed,
    )
    result.save(fit_dir)
    progress.close()
    if given is not None and refit:
        _note(f"{identity.name}: the fit in {given} textured and made a face asset", quiet)
        return None
    if not refit:
        _note(
            f"{identity.name}: fit {fit} of {photo_path.name} reused, its face asset made "
            "again (another framing, blendshapes or asset format)",
            quiet,
        )
        return None
    p = result.pose
    _note(
        f"{identity.name}: fitted {photo_path.name} (yaw {p.yaw:+.1f}, pitch {p.pitch:+.1f}, "
        f"NME {result.nme:.3f})",
        quiet,
    )
    return shared


def _given_fit(fit_dir, identities: list[Identity], model: MorphableModel) -> Path | None:
    """The fit folder make was given, checked to be one of the single input photo with
    ``model`` (store.check_reuse); None without."""
    if fit_dir is None:
        return None
    from ..reconstruct import read_photo

    if len(identities) != 1 or len(identities[0].photos) != 1:
        raise FacesetError("--fit DIR takes the fit of a single photo: give that photo as INPUT")
    store.check_reuse(fit_dir, read_photo(identities[0].photos[0]), model.name)
    return Path(fit_dir)


def chunks_of(identity: str, views: list[View], fits: int = 1) -> list[Task]:
    """The chunks of an identity's views: view i rendered from fit i mod ``fits``."""
    tasks = []
    for fit in range(fits):
        indexed = list(enumerate(views))[fit::fits]
        tasks += [
            Task(identity, len(tasks) + c, tuple(indexed[s : s + CHUNK_SIZE]), fit)
            for c, s in enumerate(range(0, len(indexed), CHUNK_SIZE))
        ]
    return tasks


def make_dataset(
    source: str | Path,
    out: str | Path,
    spec: DatasetSpec,
    model: MorphableModel,
    identity: str | None = None,
    engine: str = "local",
    workers: int | None = None,
    address: str | None = None,
    quiet: bool = False,
    progress=None,
    fit_dir: str | Path | None = None,
    steps=None,
) -> MakeReport:
    """Make (or resume) the dataset of ``source`` in ``out``; ``progress(done, total)`` is
    called as chunks finish and ``steps(step, stage)`` as each photo's fit, texture and files
    progress (for a caller's own progress display); ``fit_dir``: the folder ``faceset fit``
    wrote for the (single) photo, used instead of fitting it again."""
    start = time.perf_counter()
    out = Path(out)
    identities = find_identities(source, identity)
    given = _given_fit(fit_dir, identities, model)
    views = spec.views()
    for expression in spec.expressions:
        expression.check(model.expression_names)
    blendshapes = sorted({k for v in views for k, _ in v.expression.weights})
    photographed = any(v.expression.photographed for v in views)
    check_folder_size(spec, len(views))
    writer = DatasetWriter(out, spec)
    report = MakeReport(out)
    fits = spec.data["fits"]
    processes = fit_processes(workers, fits)
    assets: dict[str, Path] = {}  # engines.asset_key(identity, fit) -> face asset
    for ident in tqdm(
        identities, desc="fitting", unit="photo", disable=quiet or len(identities) == 1, leave=False
    ):
        try:
            paths, made = prepare_assets(
                model, ident, spec, out, blendshapes, quiet, photographed, given, steps, processes
            )
            if made and writer.forget(ident.name):
                _note(
                    f"{ident.name}: its face assets were made again, so its images are "
                    "rendered again",
                    quiet,
                )
        except FacesetError as exc:
            if len(identities) == 1:
                raise
            report.skipped.append(f"{ident.name}: {exc}")
            _note(f"{ident.name} skipped: {exc}", quiet)
            continue
        assets.update((asset_key(ident.name, fit), p) for fit, p in enumerate(paths))
    if not assets:
        raise FacesetError("no identity could be fitted: " + "; ".join(report.skipped))
    report.identities = [i.name for i in identities if i.name in assets]
    all_tasks = [t for name in report.identities for t in chunks_of(name, views, fits)]
    todo = [t for t in all_tasks if not writer.is_done(t.identity, t.chunk)]
    images_todo = sum(len(t.views) for t in todo)
    background = spec.data["background"]
    images = folder_images(background["folder"]) if background["type"] == "folder" else ()
    settings = RenderSettings.of(spec, images)
    if len(todo) < len(all_tasks):
        _note(
            f"resuming: {len(all_tasks) - len(todo)} of {len(all_tasks)} chunks already done", quiet
        )
    bar = tqdm(total=images_todo, desc="rendering", unit="img", disable=quiet, smoothing=0.1)
    render_start = time.perf_counter()
    try:
        for task, result in run(todo, assets, settings, engine, workers, address):
            writer.write_chunk(task.identity, task.chunk, result)
            report.rendered += len(result.rows)
            bar.update(len(result.rows))
            if progress is not None:
                progress(report.rendered, images_todo)
    finally:
        bar.close()
        report.images = writer.finish((t.identity, t.chunk) for t in all_tasks)
        report.render_seconds = time.perf_counter() - render_start
    first = FaceAsset.load(next(iter(assets.values())))
    plot_views(out / "views.png", views, first.neutral[first.keep])
    chunks = [(t.identity, t.chunk) for t in all_tasks]
    read = None if writer.layout == "files" else functools.partial(writer.image_bytes, chunks)
    write_contact_sheets(open_dataset(out), read=read)
    landmarker = spec.fit_options()[0].landmarker
    write_card(out, spec, report.identities, report.images, model.name, landmarker)
    report.seconds = time.perf_counter() - start
    return report

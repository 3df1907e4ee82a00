"""faceset: one face photo in, a large labelled face dataset out.

The pipeline (see docs/design.md): detect the face and its landmarks, fit a 3D morphable
model, map the photo onto the fitted face, and render it under many poses, lights and
expressions. The three calls of the command line, with keyword-only options:

    >>> import faceset
    >>> result = faceset.fit("photo.jpg", optimizer="lm")         # doctest: +SKIP
    >>> result.pose.yaw, result.nme                                 # doctest: +SKIP
    >>> result.save("fit/")                                         # doctest: +SKIP
    >>> faceset.make("photo.jpg", "out/", spec={"size": 128})       # doctest: +SKIP
    >>> faceset.validate("real/", "labels.csv", "report/")          # doctest: +SKIP

Each imports its machinery on first use (``import faceset`` stays light).
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .dataset.make import MakeReport
    from .model.morphable import MorphableModel
    from .reconstruct import Reconstruction

__version__ = "0.1.0"
__all__ = ["__version__", "fit", "make", "validate"]

PathLike = str | os.PathLike


def _model(model, quiet: bool = False) -> MorphableModel:
    from .model.morphable import MorphableModel
    from .model.store import load_model

    return model if isinstance(model, MorphableModel) else load_model(model, progress=not quiet)


def fit(
    photo,
    *,
    model: MorphableModel | str | None = None,
    landmarks=None,
    landmarks_source: str = "file",
    detector: str = "hog",
    landmarker: str = "dlib",
    face_index: int | None = None,
    face_box: str | tuple[float, float, float, float] | None = None,
    optimizer: str = "de+lm",
    projection: str = "weak_perspective",
    focal: float | None = None,
    shape_modes: int = 70,
    diffusion: int = 20,
    population: int = 50,
    generations: int = 40,
    time_budget: float | None = None,
    silhouette: bool = False,
    light_direction: tuple[float, float] | None = None,
    ambient_share: float | None = None,
    seed: int = 0,
    texture: str = "projection",
    texture_size: int = 512,
    initial=None,
    progress: Callable[[str, int, float], None] | None = None,
) -> Reconstruction:
    """Fit a morphable model to one photo (a path or an RGB array) and map its texture, as
    ``faceset fit`` does; ``.save(dir)`` on the result writes what ``faceset fit -o dir``
    writes.

    ``model``: a :class:`~faceset.model.MorphableModel`, a model name or path (default: the
    model store's). ``landmarks`` (68, 2) skip detection (``landmarks_source="mediapipe"``:
    MediaPipe's markup). ``detector`` / ``landmarker``: registered names (image/registry.py).
    ``texture``: "projection", "mls" or "none". ``initial``: a :class:`~faceset.scene.Scene`
    to start the rigid stage from. The other options are ``faceset fit``'s
    (:class:`~faceset.fitting.FitOptions`). Returns a
    :class:`~faceset.reconstruct.Reconstruction` (``.pose``, ``.nme``, ``.fit``,
    ``.texture``).
    """
    from .fitting.pipeline import FitOptions
    from .reconstruct import read_photo, reconstruct

    options = FitOptions(
        detector=detector,
        landmarker=landmarker,
        face_index=face_index,
        face_box=face_box,
        diffusion=diffusion,
        optimizer=optimizer,
        projection=projection,
        focal=focal,
        shape_modes=shape_modes,
        population=population,
        generations=generations,
        time_budget=time_budget,
        silhouette=silhouette,
        light_direction=light_direction,
        ambient_share=ambient_share,
        seed=seed,
    )
    rgb = read_photo(photo)
    return reconstruct(
        rgb,
        _model(model),
        options,
        landmarks=landmarks,
        source=landmarks_source,
        texture_method=texture,
        texture_size=texture_size,
        initial=initial,
        progress=progress,
    )


def make(
    source: PathLike,
    out: PathLike,
    *,
    spec: dict | PathLike | Any | None = None,
    model: MorphableModel | str | None = None,
    views: PathLike | None = None,
    identity: str | None = None,
    engine: str = "local",
    workers: int | None = None,
    address: str | None = None,
    quiet: bool = True,
    progress: Callable[[int, int], None] | None = None,
    fit_dir: PathLike | None = None,
) -> MakeReport:
    """Make (or resume) the labelled dataset of ``source`` (a photo or a folder) in ``out``,
    as ``faceset make`` does.

    ``spec``: a :class:`~faceset.dataset.spec.DatasetSpec`, a mapping in its format, or a
    YAML/JSON file (default: the default spec; docs/dataset.md). ``model``: as in
    :func:`fit` (default: the spec's). ``views``: a CSV of controlled views replacing the
    spec's. ``progress(done, total)`` is called as chunks finish. ``fit_dir``: the folder
    :func:`fit` (``faceset fit``) wrote for the photo, used instead of fitting it again (checked
    to be of the same photo and model)."""
    from .dataset.inputs import find_identities
    from .dataset.make import make_dataset
    from .dataset.spec import DatasetSpec
    from .dataset.views import read_views_csv

    if isinstance(spec, DatasetSpec):
        parsed = spec
    elif spec is None or isinstance(spec, dict):
        parsed = DatasetSpec.parse(spec or {})
    else:
        parsed = DatasetSpec.load(Path(spec))
    if views is not None:
        parsed = parsed.with_views(read_views_csv(Path(views)))
    find_identities(source, identity)  # a bad input fails before the model loads
    chosen = _model(model if model is not None else parsed.data["model"], quiet)
    return make_dataset(
        source,
        out,
        parsed,
        chosen,
        identity=identity,
        engine=engine,
        workers=workers,
        address=address,
        quiet=quiet,
        progress=progress,
        fit_dir=fit_dir,
    )


def validate(
    real: PathLike,
    labels: PathLike,
    out: PathLike,
    *,
    spec: dict | PathLike | None = None,
    model: MorphableModel | str | None = None,
    max_yaw: float = 45.0,
    recognisers: tuple[str, ...] | None = None,
    draws: int | None = None,
    first_draw: int = 0,
    variants: tuple[str, ...] = (),
    quiet: bool = True,
) -> dict:
    """Run the recognition experiment on the labelled real photos and write its report into
    ``out``, as ``faceset validate`` does; returns the results (``results.json``) with the
    report's path under ``"report"``.

    ``spec``: a partial dataset spec (a mapping or a file) for the synthetic images;
    ``recognisers``: "eigenfaces" and/or "embedding" (default both). ``draws``: independent
    draws (fit and view seeds; default validate/experiment.py's ``DRAWS``), from draw
    ``first_draw`` on; ``variants``: labelled runs that read more than the input photos
    (validate/experiment.py ``VARIANTS``)."""
    from .dataset.spec import DatasetSpec, read_spec_file
    from .validate.experiment import run_validation
    from .validate.report import write_report

    if spec is None or isinstance(spec, dict):
        data = dict(spec or {})
    else:
        data = read_spec_file(Path(spec)) or {}
    DatasetSpec.parse(data)  # validates; run_validation keeps what is not the protocol's
    chosen = {} if recognisers is None else {"recognisers": tuple(dict.fromkeys(recognisers))}
    if draws is not None:
        chosen["draws"] = draws
    results = run_validation(
        real,
        labels,
        out,
        _model(model if model is not None else data.get("model"), quiet),
        data,
        max_yaw=max_yaw,
        quiet=quiet,
        first_draw=first_draw,
        variants=tuple(variants),
        **chosen,
    )
    results["report"] = str(write_report(results, Path(out)))
    return results


# ``faceset.validate`` names the function above and the subpackage of the experiment: importing
# the subpackage binds its module over the name. It is imported here (its __init__ holds no
# code) and the function bound again, so that importing its modules later leaves the function.
_validate = validate
importlib.import_module(f"{__name__}.validate")
validate = _validate  # noqa: F811
del _validate

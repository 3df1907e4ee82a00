"""The model store: where morphable models are found, listed and installed.

A model is named by ``--model NAME|PATH``; without it, by the ``FACESET_MODEL`` environment
variable; without that, the default ``ict``. A path may be a faceset/ICT ``.npz``, a BFM 2009
``.mat``, a BFM 2017/2019 ``.h5`` or an ICT-FaceKit ``FaceXModel`` folder. A name is looked up
in order in

1. the user cache, ``$FACESET_CACHE`` or ``$XDG_CACHE_HOME/faceset`` (``~/.cache/faceset``),
   under ``models/NAME.npz`` (where ``faceset models install`` puts models);
2. ``shared/models/`` beside a parent folder of the working directory or of this package
   (the development checkout and CI keep the ICT model there).

``synthetic`` is the procedural test head, always available.
"""

from __future__ import annotations

import functools
import os
import tarfile
import tempfile
import urllib.error
import urllib.request
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..errors import FacesetError, ModelFormatError, ModelNotFoundError
from .bfm import load_bfm2009, load_bfm_h5
from .fingerprint import fingerprint, mismatch
from .ict import load_ict_folder
from .morphable import MorphableModel
from .npz import load_npz, save_npz
from .synthetic import synthetic_model

ENV_MODEL = "FACESET_MODEL"
ENV_CACHE = "FACESET_CACHE"
DEFAULT_MODEL = "ict"

ICT_COMMIT = "da5f95a607f5e6b37755b38d3385d7f2853732e5"
ICT_URL = f"https://github.com/ICT-VGL/ICT-FaceKit/archive/{ICT_COMMIT}.zip"

# The fingerprint of ICT-FaceKit's FaceXModel at ICT_COMMIT, converted (see fingerprint.py).
ICT_FINGERPRINT = {
    "vertices": 26719,
    "shape_modes": 100,
    "expressions": 53,
    "topology_sha256": "9c007a1d61d8895bfe964aa0fa107d384e86625b19853db232cd5c15b46249d6",
    "mean_sha256": "92e87293b7e3c5bf2c013b94f15c0cf06f429cf046df6edfbfb719f77dd76781",
    "stats": {
        "shape_basis": [9275.841727137566, 94687.32288229465, 9318.659559815474],
        "expression_basis": [-1653.0062168240547, 108832.88097399473, 97561.47553677286],
        "uv": [67384.69564576936, 67384.69564576936, 179549.27238930052],
    },
}


@dataclass(frozen=True)
class KnownModel:
    name: str
    description: str
    licence: str
    development_path: str | None  # relative to shared/models/
    installable: bool


KNOWN_MODELS = {
    "ict": KnownModel(
        name="ict",
        description="ICT-FaceKit Face Model Light: full head, 100 identity modes, "
        "53 expressions, UVs, no colour model",
        licence="MIT (USC Institute for Creative Technologies)",
        development_path="ict-face-model-light/ict_face_model_light.npz",
        installable=True,
    ),
    "synthetic": KnownModel(
        name="synthetic",
        description="procedural test head: 6,913 vertices, 24 shape and 10 colour modes, "
        "5 expressions",
        licence="part of faceset",
        development_path=None,
        installable=False,
    ),
}


def cache_dir() -> Path:
    """The user cache folder of faceset."""
    if os.environ.get(ENV_CACHE):
        return Path(os.environ[ENV_CACHE]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "faceset"


def installed_path(name: str) -> Path:
    return cache_dir() / "models" / f"{name}.npz"


def development_dirs() -> list[Path]:
    """``shared/models`` folders beside the parents of the working directory and package."""
    found: list[Path] = []
    for start in (Path.cwd().resolve(), Path(__file__).resolve()):
        for parent in (start, *start.parents):
            candidate = parent / "shared" / "models"
            if candidate.is_dir() and candidate not in found:
                found.append(candidate)
    return found


@dataclass(frozen=True)
class ModelLocation:
    """Where a model name resolved to (``path`` None for the built-in synthetic model)."""

    name: str
    path: Path | None
    source: str  # "path", "cache", "development" or "built-in"


def _not_found(name: str) -> ModelNotFoundError:
    if name in KNOWN_MODELS and KNOWN_MODELS[name].installable:
        how = (
            f"run `faceset models install {name}` (downloads it) or "
            f"`faceset models install {name} --from FOLDER_OR_ARCHIVE`"
        )
    else:
        how = "pass --model PATH to a .npz, .mat, .h5 or FaceXModel folder"
    return ModelNotFoundError(f"model {name!r} is not installed: {how}")


def locate(spec: str | os.PathLike | None = None) -> ModelLocation:
    """Resolve a model name or path (see the module docstring) without loading it."""
    if spec is None:
        spec = os.environ.get(ENV_MODEL) or DEFAULT_MODEL
    text = str(spec)
    path = Path(text).expanduser()
    looks_like_path = os.sep in text or path.suffix in (".npz", ".mat", ".h5") or path.exists()
    if looks_like_path:
        if not path.exists():
            raise ModelNotFoundError(f"model path {path} does not exist")
        return ModelLocation(name=path.stem, path=path, source="path")
    if text == "synthetic":
        return ModelLocation(name="synthetic", path=None, source="built-in")
    cached = installed_path(text)
    if cached.is_file():
        return ModelLocation(name=text, path=cached, source="cache")
    known = KNOWN_MODELS.get(text)
    if known and known.development_path:
        for folder in development_dirs():
            candidate = folder / known.development_path
            if candidate.is_file():
                return ModelLocation(name=text, path=candidate, source="development")
    raise _not_found(text)


def load_path(path: Path, name: str | None = None, progress: bool = True) -> MorphableModel:
    """Load a model file or folder by its kind (``progress``: the bar of a FaceXModel
    folder's morph targets)."""
    if path.is_dir():
        npz_files = sorted(path.glob("*.npz"))
        if len(npz_files) == 1:
            return load_npz(npz_files[0], name=name)
        return load_ict_folder(path, name=name or path.name, progress=progress)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return load_npz(path, name=name)
    if suffix == ".mat":
        return load_bfm2009(path, name=name or path.stem)
    if suffix == ".h5":
        return load_bfm_h5(path, name=name)
    raise ModelFormatError(f"{path}: unknown model format (expected .npz, .mat, .h5 or a folder)")


@functools.lru_cache(maxsize=4)
def _load_cached(name: str, path: str | None, mtime: float, progress: bool) -> MorphableModel:
    if path is None:
        return synthetic_model()
    return load_path(Path(path), name=name, progress=progress)


def load_model(spec: str | os.PathLike | None = None, progress: bool = True) -> MorphableModel:
    """Find and load a model (cached in the process while its file is unchanged);
    ``progress`` False: no progress bar (``faceset -q``)."""
    loc = locate(spec)
    mtime = loc.path.stat().st_mtime if loc.path is not None else 0.0
    path = None if loc.path is None else str(loc.path)
    return _load_cached(loc.name, path, mtime, progress)


def list_models() -> list[dict]:
    """Known and installed models with where each is found (or why not)."""
    rows = []
    names = list(KNOWN_MODELS)
    models_dir = cache_dir() / "models"
    if models_dir.is_dir():
        names += sorted(p.stem for p in models_dir.glob("*.npz") if p.stem not in names)
    for name in names:
        known = KNOWN_MODELS.get(name)
        try:
            loc = locate(name)
            where = str(loc.path) if loc.path else "built-in"
            status = loc.source
        except ModelNotFoundError:
            where, status = "-", "not installed"
        rows.append(
            {
                "name": name,
                "status": status,
                "location": where,
                "description": known.description if known else "installed model",
            }
        )
    return rows


def describe(model: MorphableModel) -> dict:
    """What ``faceset models info`` prints about a model."""
    return {
        "name": model.name,
        "vertices": model.n_vertices,
        "triangles": len(model.triangles),
        "shape_modes": model.n_shape_modes,
        "expressions": model.n_expressions,
        "expression_names": list(model.expression_names),
        "colour_modes": model.n_colour_modes,
        "has_colour_model": model.colour_mean is not None,
        "has_uv": model.uv is not None,
        "landmarks": 0 if model.landmarks is None else len(model.landmarks),
        "regions": {k: len(v) for k, v in sorted(model.regions.items())},
        "extent_cm": [round(float(v), 2) for v in np.ptp(model.mean, axis=0)],  # no float32 noise
    }


# --- installing -------------------------------------------------------------------------


def _download(url: str, target: Path, progress: bool) -> None:
    try:
        with urllib.request.urlopen(url, timeout=30) as response, open(target, "wb") as out:
            total = int(response.headers.get("Content-Length") or 0) or None
            with tqdm(
                total=total, unit="B", unit_scale=True, desc="downloading", disable=not progress
            ) as bar:
                while chunk := response.read(1 << 20):
                    out.write(chunk)
                    bar.update(len(chunk))
    except (urllib.error.URLError, OSError, ValueError) as exc:
        reason = getattr(exc, "reason", None) or exc
        raise FacesetError(
            f"cannot download {url}: {reason}; on a machine with internet download it and run "
            "`faceset models install ict --from ARCHIVE`"
        ) from None


def _safe_members(names: list[str], root: Path) -> None:
    for name in names:
        target = (root / name).resolve()
        if root.resolve() not in (target, *target.parents):
            raise FacesetError(f"refusing archive member outside the target folder: {name}")


def _unpack(archive: Path, into: Path) -> None:
    try:
        if zipfile.is_zipfile(archive):
            with zipfile.ZipFile(archive) as zf:
                _safe_members(zf.namelist(), into)
                zf.extractall(into)
        elif tarfile.is_tarfile(archive):
            with tarfile.open(archive) as tf:
                _safe_members(tf.getnames(), into)
                tf.extractall(into, filter="data")
        else:
            raise FacesetError(f"{archive} is neither a folder nor a zip or tar archive")
    except (zipfile.BadZipFile, tarfile.TarError, EOFError) as exc:
        raise FacesetError(f"cannot unpack {archive}: {exc}") from None


def install(
    name: str = "ict",
    source: str | None = None,
    expected: dict | None = ICT_FINGERPRINT,
    progress: bool = True,
) -> Path:
    """Install a model into the user cache and return the installed file.

    ``source`` is a URL, a local archive or a folder; by default the ICT-FaceKit archive at
    the pinned commit is downloaded. The converted arrays must match ``expected``
    (see fingerprint.py), so a changed or corrupt download is refused.
    """
    known = KNOWN_MODELS.get(name)
    if known is None or not known.installable:
        installable = ", ".join(k for k, m in KNOWN_MODELS.items() if m.installable)
        raise FacesetError(f"cannot install {name!r}: installable models are {installable}")
    source = source or ICT_URL
    with tempfile.TemporaryDirectory(prefix="faceset-install-") as tmp:
        tmp_path = Path(tmp)
        if source.startswith(("http://", "https://")):
            archive = tmp_path / "download"
            _download(source, archive, progress)
            folder = tmp_path / "unpacked"
            _unpack(archive, folder)
        else:
            local = Path(source).expanduser()
            if not local.exists():
                raise FacesetError(f"install source {local} does not exist")
            if local.is_file() and local.suffix.lower() in MODEL_FILE_SUFFIXES:
                raise FacesetError(
                    f"{local} is a model file, which needs no installing: use it as it is, "
                    f"with --model {local} or FACESET_MODEL={local} (install --from takes an "
                    "ICT-FaceKit FaceXModel folder or a repository archive)"
                )
            if local.is_dir():
                folder = local
            else:
                folder = tmp_path / "unpacked"
                _unpack(local, folder)
        model = load_ict_folder(folder, name=name, progress=progress)
    if expected is not None:
        problem = mismatch(fingerprint(model), expected)
        if problem:
            raise FacesetError(
                f"the converted {name} model does not match the published one ({problem}); "
                "the download may be corrupt or from another version"
            )
    target = installed_path(name)
    save_npz(model, target, delta_dtype=np.float16)
    _load_cached.cache_clear()
    return target


MODEL_FILE_SUFFIXES = (".npz", ".mat", ".h5")  # what --model PATH loads directly


def uninstall(name: str) -> bool:
    """Remove an installed model from the cache; True if there was one."""
    path = installed_path(name)
    if path.is_file():
        path.unlink()
        return True
    return False


def clear_cache() -> None:
    """Forget the models loaded in this process (after installing or in tests)."""
    _load_cached.cache_clear()


__all__ = [
    "DEFAULT_MODEL",
    "ENV_CACHE",
    "ENV_MODEL",
    "ICT_COMMIT",
    "ICT_URL",
    "KNOWN_MODELS",
    "ModelLocation",
    "cache_dir",
    "clear_cache",
    "describe",
    "install",
    "list_models",
    "load_model",
    "load_path",
    "locate",
    "uninstall",
]

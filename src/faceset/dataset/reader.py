"""Read a dataset folder that ``faceset make`` wrote: the one interface to its layout.

``open_dataset(OUT)`` gives a :class:`Dataset`: the manifest's rows (one per image: the
labels, the landmarks, the face box, the degradations), the spec it was made with, the
identities, each identity's fits (``fit.json``: pose, landmarks, fidelity) and face assets,
and the paths of the images. ``validate``, the web page and the plots read a dataset through
it, so that the layout (dataset/writer.py's module docstring) is written down in two places
only: here and in the writer.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import pyarrow.parquet as pq

from ..errors import FacesetError
from .spec import DatasetSpec

MANIFEST = "manifest.parquet"
SPEC_FILE = "spec.yaml"
FITS_FOLDER = "fits"  # fits/<identity>/ the first fit, fits/<identity>/fit<k>/ the k-th restart


def fit_folder(out: str | Path, identity: str, fit: int = 0) -> Path:
    """Where ``faceset make`` keeps an identity's ``fit``-th fit (spec ``fits``) and its face
    asset in the dataset folder ``out``."""
    folder = Path(out) / FITS_FOLDER / identity
    return folder / f"fit{fit}" if fit else folder


@dataclass(frozen=True)
class Dataset:
    """A finished dataset folder (see the module docstring); read lazily, file by file."""

    root: Path

    @functools.cached_property
    def spec(self) -> DatasetSpec:
        """The complete spec the dataset was made with (``spec.yaml``)."""
        return DatasetSpec.load(self.root / SPEC_FILE)

    def rows(self, columns: list[str] | None = None) -> list[dict]:
        """The manifest's rows in image order, all columns or only ``columns``."""
        try:
            return pq.read_table(self.root / MANIFEST, columns=columns).to_pylist()
        except (OSError, KeyError, ValueError) as exc:
            raise FacesetError(f"cannot read the manifest of {self.root}: {exc}") from None

    @functools.cached_property
    def identities(self) -> tuple[str, ...]:
        """The identities that have images, in the manifest's order."""
        return tuple(dict.fromkeys(r["identity"] for r in self.rows(["identity"])))

    def fit_folder(self, identity: str, fit: int = 0) -> Path:
        """The folder of an identity's ``fit``-th fit (``faceset fit``'s outputs and the face
        asset made from them)."""
        return fit_folder(self.root, identity, fit)

    def fit(self, identity: str, fit: int = 0) -> dict:
        """An identity's ``fit``-th fit as ``fit.json`` holds it (reconstruct/store.save)."""
        from ..fitting.result import FIT_JSON  # here: reading rows needs no fitting code

        path = self.fit_folder(identity, fit) / FIT_JSON
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise FacesetError(f"{self.root} has no readable fit of {identity!r}: {exc}") from None

    def image_path(self, file_name: str) -> Path:
        """The path of an image (or map) by its manifest ``file_name``."""
        return self.root / file_name

    def image_of(self, index: int) -> Path | None:
        """The path of the image whose manifest ``index`` is ``index``; None if it has none."""
        for row in self.rows(["index", "file_name"]):
            if row["index"] == index:
                return self.image_path(row["file_name"])
        return None


def open_dataset(out: str | Path) -> Dataset:
    """The dataset ``faceset make`` wrote into ``out`` (a one-line error if there is none)."""
    root = Path(out)
    if not (root / MANIFEST).is_file():
        raise FacesetError(f"{root} is not a finished faceset dataset (no {MANIFEST})")
    return Dataset(root)

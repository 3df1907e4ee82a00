"""The dataset on disk: images, ``metadata.csv`` (Hugging Face ``imagefolder``),
``manifest.parquet``, ``spec.yaml``, and the per-chunk state that makes a run resumable.

Layout of ``OUT``::

    spec.yaml                   the complete spec (a run is reproduced from it)
    images/<identity>/<index>.png
    masks/ depth/ normals/      optional maps, same names
    metadata.csv                file_name + labels (imagefolder; torchvision's ImageFolder
                                reads images/ by identity folder)
    manifest.parquet            the same rows plus landmarks, face box, degradations
    fits/<identity>/            the fit of each input photo
    .faceset/chunks/<identity>/<chunk>.parquet   the rows of each finished chunk

Every file is written atomically (a temporary name, then a rename), a chunk's rows only after
its images, so a killed run leaves complete images, complete chunk files and the previous
manifest: the next run skips the finished chunks and writes the rest. The manifest and the
metadata are streamed from the chunk files, one at a time (memory stays flat). The folder is
read back by dataset/reader.py (``open_dataset``), the one reader of this layout.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..atomic import atomic_path, write_bytes, write_text
from ..errors import FacesetError
from .chunk import ChunkResult
from .reader import MANIFEST, SPEC_FILE
from .spec import DatasetSpec

METADATA_COLUMNS = (
    "file_name",
    "identity",
    "yaw",
    "pitch",
    "roll",
    "light_azimuth",
    "light_elevation",
    "expression",
    "source",
    "seed",
)
STATE = ".faceset"


class DatasetWriter:
    """Writes one dataset folder; refuses a folder that holds a dataset of another spec."""

    def __init__(self, out: str | Path, spec: DatasetSpec):
        self.out = Path(out)
        self.spec = spec
        saved = self.out / SPEC_FILE
        text = spec.to_yaml()
        if saved.exists():
            if saved.read_text() != text:
                raise FacesetError(
                    f"{self.out} holds a dataset made with another spec (see its spec.yaml): "
                    "use a new output folder, or the same spec to resume"
                )
            self._remove_partial_files()
        else:
            self.out.mkdir(parents=True, exist_ok=True)
            write_text(saved, text)
        self.chunks = self.out / STATE / "chunks"

    def _remove_partial_files(self) -> None:
        """Temporary files a killed run left behind (atomic writes that never finished)."""
        for folder in ("images", "masks", "depth", "normals", STATE):
            for path in (self.out / folder).rglob(".*.tmp*"):
                path.unlink(missing_ok=True)

    def _chunk_file(self, identity: str, chunk: int) -> Path:
        return self.chunks / identity / f"{chunk:06d}.parquet"

    def is_done(self, identity: str, chunk: int) -> bool:
        return self._chunk_file(identity, chunk).exists()

    def forget(self, identity: str) -> int:
        """Mark an identity's finished chunks unfinished (its face assets were made again, so
        its images are rendered again: a dataset never mixes two assets' images); returns
        how many there were."""
        done = sorted((self.chunks / identity).glob("*.parquet"))
        for path in done:
            path.unlink()
        return len(done)

    def write_chunk(self, identity: str, chunk: int, result: ChunkResult) -> None:
        """The chunk's files, then its rows (the mark that it is finished)."""
        for name, data in result.files.items():
            path = self.out / name
            path.parent.mkdir(parents=True, exist_ok=True)
            write_bytes(path, data)
        path = self._chunk_file(identity, chunk)
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            pq.write_table(pa.Table.from_pylist(result.rows), tmp)

    def finish(self, chunks: Iterable[tuple[str, int]]) -> int:
        """Write manifest.parquet and metadata.csv from the finished ``chunks`` (identity,
        chunk) in that order; returns the number of rows."""
        count = 0
        writer = None
        with (
            atomic_path(self.out / MANIFEST) as tmp,
            atomic_path(self.out / "metadata.csv") as tmp_csv,
            open(tmp_csv, "w", newline="") as fh,
        ):
            table_csv = csv.writer(fh, lineterminator="\n")
            table_csv.writerow(METADATA_COLUMNS)
            try:
                for identity, chunk in chunks:
                    path = self._chunk_file(identity, chunk)
                    if not path.exists():
                        continue
                    table = pq.read_table(path)
                    if writer is None:
                        writer = pq.ParquetWriter(tmp, table.schema)
                    writer.write_table(table.cast(writer.schema))
                    columns = [table.column(c).to_pylist() for c in METADATA_COLUMNS]
                    table_csv.writerows(zip(*columns, strict=True))
                    count += table.num_rows
            finally:
                if writer is not None:
                    writer.close()
            if writer is None:
                pq.write_table(
                    pa.table({c: pa.array([], pa.string()) for c in METADATA_COLUMNS}), tmp
                )
        return count

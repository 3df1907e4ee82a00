"""The dataset on disk: images, their labels (``manifest.parquet``, ``images/metadata.csv`` or
Parquet shards), ``spec.yaml``, and the per-chunk state that makes a run resumable.

Layout of ``OUT`` (``layout: files``, the default)::

    README.md                   the dataset card (dataset/card.py)
    spec.yaml                   the complete spec (a run is reproduced from it)
    manifest.parquet            every label of every image (MANIFEST_FIELDS), file_name
                                relative to OUT
    images/                     the image tree and nothing else:
        metadata.csv            file_name (relative to images/) + the plain labels:
                                load_dataset("imagefolder", data_dir=OUT/images)
        <identity>/<index>.png  one folder per identity: torchvision's ImageFolder(OUT/images)
    masks/ depth/ normals/      optional maps, same names
    fits/<identity>/            the fit of each input photo
    views.png, contact_sheet.*  pictures of the run
    .faceset/chunks/<identity>/<chunk>.parquet   the rows of each finished chunk

``layout: parquet`` writes no image files: each chunk's rows carry their images' bytes, and
``finish`` writes ``data/train-NNNNN-of-MMMMM.parquet`` (Hugging Face's layout, at most
SHARD_ROWS rows a shard): the manifest's columns with ``image`` (and ``mask``, ``depth``,
``normals`` where asked for) as Hugging Face ``Image`` features and ``identity`` as a
``ClassLabel`` (the features in the schema's ``huggingface`` metadata), for
``load_dataset("parquet", data_dir=OUT/data)`` or ``load_dataset(OUT)``. No folder then holds
more than a few thousand files at any size of run.

Every file is written atomically (a temporary name, then a rename), a chunk's rows only after
its images, so a killed run leaves complete images, complete chunk files and the previous
manifest: the next run skips the finished chunks and writes the rest. The manifest, the
metadata and the shards are streamed from the chunk files, one at a time (memory stays flat).
The folder is read back by dataset/reader.py (``open_dataset``), the one reader of this layout.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import yaml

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
IMAGES = "images"
SHARDS = "data"
SHARD_ROWS = 2000  # rows of one Parquet shard (about 40-200 MB of images at 128-256 px)
FOLDER_FILES = 10_000  # a folder of one identity's images holds fewer files than this

_F32, _F64 = pa.float32(), pa.float64()  # float32 for the arrays, float64 for the labels
# a map as its (key, value) pairs: Arrow's own map type has no Hugging Face feature
WEIGHTS = pa.list_(pa.struct([("key", pa.string()), ("value", _F32)]))
# The manifest: (name, type, unit or meaning). The units travel in the schema's metadata.
MANIFEST_FIELDS = (
    ("file_name", pa.string(), "the image, relative to OUT"),
    ("identity", pa.string(), "the person (one per input photo or folder)"),
    ("yaw", _F64, "degrees; > 0 turns the face toward the image's left"),
    ("pitch", _F64, "degrees; > 0 looks up"),
    ("roll", _F64, "degrees; > 0 tilts the head counter-clockwise in the image"),
    ("light_azimuth", _F64, "degrees; > 0 lights the subject's right (the image's left)"),
    ("light_elevation", _F64, "degrees; > 0 from above"),
    ("expression", pa.string(), "the expression's name"),
    ("source", pa.string(), "the input photo"),
    ("seed", pa.int64(), "the spec's seed"),
    ("index", pa.int64(), "the image's index within its identity"),
    ("kind", pa.string(), "grid, random, controlled or jitter"),
    ("group", pa.int64(), "the base view of a jitter view"),
    ("fit", pa.int64(), "which of the photo's fits rendered it"),
    ("ambient", _F64, "ambient light intensity (mean over RGB)"),
    ("intensity", _F64, "directional light intensity (mean over RGB)"),
    ("expression_weights", WEIGHTS, "blendshape name (key) -> weight (value)"),
    ("landmarks", pa.list_(pa.list_(_F32, 2), 68), "68 iBUG points (x, y), image pixels"),
    ("landmarks_visible", pa.list_(pa.bool_(), 68), "each landmark inside and not occluded"),
    ("landmarks_3d", pa.list_(pa.list_(_F32, 3), 68), "the 68 model points X (cm)"),
    ("face_box", pa.list_(_F32, 4), "x, y, width, height of the landmarks (pixels)"),
    ("camera_projection", pa.string(), "orthographic, weak_perspective or perspective"),
    ("camera_focal", _F32, "focal length f (pixels)"),
    ("camera_center", pa.list_(_F32, 2), "principal point cx, cy (pixels)"),
    ("camera_distance", _F32, "camera distance D from the origin along +z (cm)"),
    ("rotation", pa.list_(pa.list_(_F32, 3), 3), "R(yaw, pitch, roll), model to camera"),
    ("scale", pa.list_(_F32, 3), "per-axis scale s of the model"),
    ("translation", pa.list_(_F32, 3), "translation t (cm)"),
    ("blur", _F64, "Gaussian blur sigma (pixels; 0: none)"),
    ("noise", _F64, "Gaussian noise sigma (of 255; 0: none)"),
    ("jpeg", pa.int64(), "JPEG quality of the degradation (null: none)"),
    ("downscale", _F64, "down- and up-scaling factor (1: none)"),
)
MAP_FIELDS = (
    ("mask", "mask_file", "the rendered head's share of each pixel (PNG)"),
    ("depth", "depth_file", "uint16 PNG, 1/100 cm along the view axis, 0 where empty"),
    ("normals", "normals_file", "camera-space normals as RGB = n * 0.5 + 0.5 (PNG)"),
)
REPROJECTION = (
    "world = rotation @ (scale * X) + translation, d = camera_distance - world_z; "
    "x = cx + k world_x, y = cy - k world_y with k = f / camera_distance (orthographic), "
    "f / (camera_distance - translation_z) (weak_perspective), f / d (perspective); model "
    "space: cm, +x the subject's left, +y up, +z toward the camera; image y grows downward"
)


def manifest_schema(outputs: Iterable[str] = ()) -> pa.Schema:
    """The manifest's schema for a spec's extra ``outputs``, its units in the metadata
    (``faceset``: {"units": {column: text}, "reprojection": text})."""
    wanted = set(outputs)
    fields = [(n, t, u) for n, t, u in MANIFEST_FIELDS]
    fields += [(f, pa.string(), u) for o, f, u in MAP_FIELDS if o in wanted]
    units = {n: u for n, _, u in fields}
    meta = {"units": units, "reprojection": REPROJECTION}
    return pa.schema([pa.field(n, t) for n, t, _ in fields], metadata={"faceset": json.dumps(meta)})


def check_folder_size(spec: DatasetSpec, views_per_identity: int) -> None:
    """Refuse a run that would put FOLDER_FILES files or more in one identity's image folder
    (``layout: parquet`` writes none)."""
    if spec.data["layout"] == "files" and views_per_identity >= FOLDER_FILES:
        raise FacesetError(
            f"{views_per_identity} images of each identity would put more than "
            f"{FOLDER_FILES - 1} files in one folder: use 'layout: parquet' in the spec "
            "(the images in Parquet shards)"
        )


IMAGE_TYPE = pa.struct([("bytes", pa.binary()), ("path", pa.string())])  # HF Image


def _same_spec(saved: str, text: str) -> bool:
    """Does a folder's saved spec.yaml describe the dataset of ``text`` (a complete spec)?
    The saved one is completed with today's defaults first: a folder made before a key was
    added (its default the old behaviour) resumes instead of being refused; a saved spec
    that no longer parses is another spec."""
    if saved == text:
        return True
    try:
        return DatasetSpec.parse(yaml.safe_load(saved)).to_yaml() == text
    except (FacesetError, yaml.YAMLError, TypeError, ValueError):
        return False


class DatasetWriter:
    """Writes one dataset folder; refuses a folder that holds a dataset of another spec."""

    def __init__(self, out: str | Path, spec: DatasetSpec):
        self.out = Path(out)
        self.spec = spec
        self.layout = spec.data["layout"]
        self.schema = manifest_schema(spec.data["outputs"])
        self.maps = [(o, f) for o, f, _ in MAP_FIELDS if o in spec.data["outputs"]]
        saved = self.out / SPEC_FILE
        text = spec.to_yaml()
        if saved.exists():
            if not _same_spec(saved.read_text(), text):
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
        for folder in (IMAGES, "masks", "depth", "normals", SHARDS, STATE):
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
        """The chunk's files (or, for ``layout: parquet``, their bytes in its rows), then its
        rows (the mark that it is finished)."""
        table = pa.Table.from_pylist(result.rows, schema=self.schema)
        if self.layout == "files":
            for name, data in result.files.items():
                path = self.out / name
                path.parent.mkdir(parents=True, exist_ok=True)
                write_bytes(path, data)
        else:
            for column, name_field in [("image", "file_name"), *self.maps]:
                names = table.column(name_field).to_pylist()
                images = pa.array(
                    [{"bytes": result.files[n], "path": n} for n in names], IMAGE_TYPE
                )
                table = table.append_column(column, images)
        path = self._chunk_file(identity, chunk)
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp)

    def finish(self, chunks: Iterable[tuple[str, int]]) -> int:
        """Write manifest.parquet and images/metadata.csv (or the Parquet shards) from the
        finished ``chunks`` (identity, chunk) in that order; returns the number of rows."""
        paths = [self._chunk_file(i, c) for i, c in chunks]
        paths = [p for p in paths if p.exists()]
        count = 0
        with (
            atomic_path(self.out / MANIFEST) as tmp,
            pq.ParquetWriter(tmp, self.schema) as writer,
        ):
            for path in paths:
                table = pq.read_table(path, columns=self.schema.names)
                writer.write_table(table.cast(self.schema))
                count += table.num_rows
        if self.layout == "files":
            self._write_metadata(paths)
        else:
            self._write_shards(paths, count)
        return count

    def _write_metadata(self, paths: list[Path]) -> None:
        """images/metadata.csv: imagefolder's file_name is relative to the CSV's folder."""
        folder = self.out / IMAGES
        folder.mkdir(parents=True, exist_ok=True)
        prefix = IMAGES + "/"
        with atomic_path(folder / "metadata.csv") as tmp, open(tmp, "w", newline="") as fh:
            table_csv = csv.writer(fh, lineterminator="\n")
            table_csv.writerow(METADATA_COLUMNS)
            for path in paths:
                table = pq.read_table(path, columns=list(METADATA_COLUMNS))
                columns = [table.column(c).to_pylist() for c in METADATA_COLUMNS]
                columns[0] = [n.removeprefix(prefix) for n in columns[0]]
                table_csv.writerows(zip(*columns, strict=True))

    def identities(self, paths: list[Path]) -> list[str]:
        """The class names of ``identity`` (sorted): the ClassLabel's index is the position."""
        return sorted({p.parent.name for p in paths})

    def shard_schema(self, names: list[str]) -> pa.Schema:
        """The shards' schema: the manifest's with identity an int64 class index and the
        images as HF Image structs, the Hugging Face features in its metadata."""
        fields = [
            pa.field("identity", pa.int64()) if f.name == "identity" else f for f in self.schema
        ]
        images = ["image", *(o for o, _ in self.maps)]
        fields = [pa.field(c, IMAGE_TYPE) for c in images] + fields
        features = {c: {"_type": "Image"} for c in images}
        features["identity"] = {"_type": "ClassLabel", "names": names}
        meta = dict(self.schema.metadata)
        meta[b"huggingface"] = json.dumps({"info": {"features": features}}).encode()
        return pa.schema(fields, metadata=meta)

    def image_bytes(self, chunks: Iterable[tuple[str, int]], names: list[str]) -> dict:
        """The encoded images of ``names`` (file names) from the finished chunks' rows
        (``layout: parquet``, where no image files exist)."""
        wanted, found = set(names), {}
        for identity, chunk in chunks:
            path = self._chunk_file(identity, chunk)
            if not path.exists():
                continue
            table = pq.read_table(path, columns=["file_name", "image"])
            columns = (table.column(c).to_pylist() for c in table.column_names)
            for name, image in zip(*columns, strict=True):
                if name in wanted:
                    found[name] = image["bytes"]
            if len(found) == len(wanted):
                break
        return found

    def _write_shards(self, paths: list[Path], count: int) -> None:
        """data/train-NNNNN-of-MMMMM.parquet, SHARD_ROWS rows each (the last fewer); shards
        of an earlier, differently sized run are removed."""
        names = self.identities(paths)
        schema = self.shard_schema(names)
        index = {n: i for i, n in enumerate(names)}
        n_shards = max(1, -(-count // SHARD_ROWS))
        folder = self.out / SHARDS
        folder.mkdir(parents=True, exist_ok=True)
        wanted = [folder / f"train-{k:05d}-of-{n_shards:05d}.parquet" for k in range(n_shards)]
        for old in folder.glob("train-*.parquet"):
            if old not in wanted:
                old.unlink()
        pending: list[pa.Table] = []
        rows = shard = 0
        for path in paths:
            table = pq.read_table(path)
            ids = pa.array([index[i] for i in table.column("identity").to_pylist()], pa.int64())
            table = table.set_column(table.schema.get_field_index("identity"), "identity", ids)
            pending.append(table.select(schema.names).cast(schema))
            rows += table.num_rows
            while rows >= SHARD_ROWS or (path is paths[-1] and rows):
                whole = pa.concat_tables(pending)
                head, rest = whole.slice(0, SHARD_ROWS), whole.slice(SHARD_ROWS)
                with atomic_path(wanted[shard]) as tmp:
                    pq.write_table(head, tmp)
                shard += 1
                pending, rows = ([rest] if rest.num_rows else []), rest.num_rows
        if not paths:
            with atomic_path(wanted[0]) as tmp:
                pq.write_table(schema.empty_table(), tmp)

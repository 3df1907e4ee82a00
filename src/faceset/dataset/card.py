"""The dataset card, ``OUT/README.md``: what a user of the dataset reads first.

Hugging Face's card format: a YAML header (``configs``: which files ``load_dataset(OUT)``
reads, so that it never scans the fits and pictures, and for the image files their
``features``, ``identity`` a class label) followed by Markdown: the features and their units, the
morphable model and landmarker with their terms, the spec, and the consent the person
photographed must have given.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from ..atomic import write_text
from ..model.store import KNOWN_MODELS
from .spec import DatasetSpec
from .writer import IMAGES, MANIFEST_FIELDS, MAP_FIELDS, METADATA_COLUMNS, SHARDS

# The terms of the landmark models a fit can use (``fit.landmarker``).
LANDMARKER_TERMS = {
    "dlib": "dlib's 68-point shape predictor (face_recognition_models), trained on iBUG "
    "300-W, whose terms exclude commercial use",
    "facemesh": "MediaPipe's face mesh model (bundled with faceset), Apache-2.0",
    "mediapipe": "MediaPipe's attention face mesh (mediapipe 0.10.14), Apache-2.0",
}
CONSENT = (
    "Every image shows a real person's face, reconstructed from their photo. Make, use and "
    "share this dataset only with the consent of each person photographed (and within the "
    "terms of the photos' source); a face is personal data in most jurisdictions."
)


def imagefolder_features(identities: list[str]) -> list[dict]:
    """The card's features of images/metadata.csv: ``identity`` a class label (its index
    the position in the sorted names)."""
    types = {"file_name": None, "identity": None, "expression": "string", "source": "string"}
    types["seed"] = "int64"
    features: list[dict] = [{"name": "image", "dtype": "image"}]
    features.append(
        {"name": "identity", "dtype": {"class_label": {"names": dict(enumerate(identities))}}}
    )
    for column in METADATA_COLUMNS[2:]:
        features.append({"name": column, "dtype": types.get(column, "float64")})
    return features


def _model_terms(name: str) -> str:
    known = KNOWN_MODELS.get(name)
    if known is not None:
        return f"`{name}`: {known.description}; licence: {known.licence}"
    return f"`{name}` (a user-supplied model: see its own licence)"


def card_text(
    spec: DatasetSpec, identities: list[str], images: int, model_name: str, landmarker: str
) -> str:
    """The card for a finished run of ``spec``."""
    layout = spec.data["layout"]
    if layout == "files":
        config = {"config_name": "default", "data_dir": IMAGES}
        loading = (
            f'load_dataset("imagefolder", data_dir="{IMAGES}")  # or load_dataset(".")\n'
            f'torchvision.datasets.ImageFolder("{IMAGES}")  # the label: identity\'s folder'
        )
        columns = ["image", *METADATA_COLUMNS[1:]]
    else:
        files = f"{SHARDS}/train-*.parquet"
        config = {"config_name": "default", "data_files": [{"split": "train", "path": files}]}
        loading = f'load_dataset("parquet", data_files="{files}")  # or load_dataset(".")'
        columns = ["image", *(n for n, _, _ in MANIFEST_FIELDS if n != "file_name")]
    if layout == "files":  # the shards carry their features in their own schema
        config["features"] = imagefolder_features(identities)
    header = {"configs": [config], "tags": ["faces", "synthetic", "3d-morphable-model"]}
    units = {n: u for n, _, u in MANIFEST_FIELDS}
    units.update({f: u for _, f, u in MAP_FIELDS})
    rows = "\n".join(f"| `{c}` | {units.get(c, 'the rendered image')} |" for c in columns)
    fit = spec.data["fit"]
    return (
        f"---\n{yaml.safe_dump(header, sort_keys=False)}---\n\n"
        "# A faceset dataset\n\n"
        f"{images} images of {len(identities)} "
        f"identit{'y' if len(identities) == 1 else 'ies'} ({', '.join(identities)}), rendered "
        "by faceset from a 3D morphable model fitted to one photo of each person.\n\n"
        f"## Loading\n\n```python\nfrom datasets import load_dataset\n{loading}\n```\n\n"
        "`manifest.parquet` holds every label of every image (the landmarks as 68 x 2 "
        "float32 with a visibility flag, the 68 model points, the camera); its schema's "
        "`faceset` metadata gives each column's unit and how to reproject the 3D points.\n\n"
        f"## Features\n\n| column | meaning |\n|---|---|\n{rows}\n\n"
        "## Models and their terms\n\n"
        f"- Morphable model: {_model_terms(model_name)}.\n"
        f"- Landmarks of the fitted photo: {LANDMARKER_TERMS.get(landmarker, landmarker)}.\n"
        "- The images inherit the terms of the input photos and of these models.\n\n"
        f"## Consent\n\n{CONSENT}\n\n"
        f"## The spec\n\n`spec.yaml` reproduces this run (`faceset make PHOTO -o OUT --spec "
        f"spec.yaml`); its fit options: optimizer {fit.get('optimizer')}, landmarker "
        f"{landmarker}.\n\n```yaml\n{spec.to_yaml()}```\n"
    )


def write_card(
    out: Path,
    spec: DatasetSpec,
    identities: list[str],
    images: int,
    model_name: str,
    landmarker: str,
) -> Path:
    """Write ``OUT/README.md`` (atomically)."""
    return write_text(
        Path(out) / "README.md", card_text(spec, identities, images, model_name, landmarker)
    )

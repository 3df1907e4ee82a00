"""What the identity ratio of ``bench/realism.py`` is made of: image size, light, pose and the
texture, each changed alone on the same face assets.

    python bench/identity_factors.py --run bench-out/realism/NAME [--persons ...] [--views 6]

Reads the fits of a ``bench/realism.py`` run (``RUN/dataset``, fit 0 of each person;
the reference descriptors cached beside it, ``RUN/../references.npz``, where the realism
bench keeps them with its default ``--fits``) and renders them again, outside ``faceset
make``, under these conditions (the same first ``--views`` pose and light draws of the
realism bench for every person and size):

- **photo**: the input photo itself, resized so that its face is as large as in the views of
  that size (the frame's side in photo pixels to ``size``); at full size its ratio is 1;
- **fitted pose, as photographed**: the head at its fitted pose, lit by the fitted light (the
  texture's round trip through the dataset's renderer, over the meshed photo), with the
  default spec's neutral expression;
- **fitted pose and expression, as photographed**: the same with the expression fitted to
  the photo (expression ``photo``): the round trip proper, which should give the photo back;
- **random pose, as photographed**: the bench's poses, the fitted light;
- **fitted pose, random light**: the fitted pose under the bench's lights;
- **random pose, random light**: the bench's own views (the default spec);
- **random pose, random light, the photo's expression**: the same views with expression
  ``photo`` instead of the default neutral one;
- **fitted pose and expression, the fitted light's direction and split** (with and without
  cast shadows) and **... as the default lamp**: the round trip proper under a light given
  as the photo's own (its direction, the fitted ambient share; then re-split as the default
  spec's one lamp): what a given light costs before it moves.

The run's fit 0 of each person is textured again by this checkout's code and baked twice,
neutral and with the fitted expression kept (the run's assets hold only the neutral face):
two checkouts on the same run's fits are paired.

Each at every ``--sizes`` (default 128, the default spec's, 256 and 512; framing auto, so the
face grows with the image). The figure is the realism bench's identity ratio (the view's
mean dlib distance to the person's other photos over the full-size input photo's), so the
rows can be read against each other: size alone is the photo row, the texture's round trip
the fitted-pose row at the largest size, and pose and light what their rows add.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import cv2
import numpy as np
from common import shared_dir
from realism import (
    IdentityReference,
    face_at,
    person_folders,
    photo_at_scale,
    references,
    view_rows,
)

CONDITIONS = (
    "photo",
    "fitted pose, as photographed",
    "fitted pose and expression, as photographed",
    "random pose, as photographed",
    "fitted pose, random light",
    "random pose, random light",
    "random pose, random light, the photo's expression",
    "fitted pose and expression, the fitted light's direction and split, no shadows",
    "fitted pose and expression, the fitted light's direction and split",
    "fitted pose and expression, the fitted light's direction as the default lamp",
)
PHOTO_EXPRESSION = ("fitted pose and expression", "the photo's expression")
FITTED_DIRECTION = "the fitted light's direction"
# RenderSettings fields that a condition sets otherwise than the default spec
SETTINGS = {
    CONDITIONS[-3]: {"ambient_share": None, "shadows": False},
    CONDITIONS[-2]: {"ambient_share": None},
}


def condition_views(condition: str, asset, rows: list[dict]):
    """The views of one condition (the bench's draws ``rows``, the asset's fitted pose)."""
    from faceset.dataset.views import PHOTOGRAPHED, Expression, View

    fitted = asset.pose
    expression = Expression.parse(PHOTOGRAPHED) if photo_expression(condition) else Expression()
    views = []
    for r in rows:
        pose = (
            (fitted.yaw, fitted.pitch, fitted.roll)
            if condition.startswith("fitted pose")
            else (r["yaw"], r["pitch"], r["roll"])
        )
        light = (
            (None, None)
            if condition.endswith("as photographed")
            else (r["light_azimuth"], r["light_elevation"])
        )
        if FITTED_DIRECTION in condition:
            light = (asset.lighting.lights[0].azimuth, asset.lighting.lights[0].elevation)
        views.append(View(*pose, *light, expression=expression, kind="random"))
    if condition.startswith("fitted pose") and (
        condition.endswith("as photographed") or FITTED_DIRECTION in condition
    ):
        return views[:1]  # one image: every draw is the same
    return views


def photo_expression(condition: str) -> bool:
    """Is ``condition`` rendered with the expression fitted to the photo?"""
    return any(part in condition for part in PHOTO_EXPRESSION)


def baked_assets(model, fit_dir: Path, photo: Path, identity: str):
    """The face assets (neutral, with the fitted expression kept) of the fit of ``model`` in
    ``fit_dir``, textured again by this checkout's code at the default spec's texture and
    framing."""
    from faceset import reconstruct as rc
    from faceset.dataset.spec import DatasetSpec

    spec = DatasetSpec.parse({})
    _, method, size = spec.fit_options()
    result = rc.texture(
        rc.store.load(fit_dir, model, rc.read_photo(photo)), size=size, method=method
    )
    return tuple(
        rc.bake(
            result,
            identity=identity,
            source=photo.name,
            blendshapes=[],
            framing=spec.data["framing"],
            photographed=photographed,
        ).asset
        for photographed in (False, True)
    )


def rendered(asset, views, size: int, **changes) -> list[tuple[np.ndarray, np.ndarray]]:
    """(image, landmark labels) of each view, rendered as ``faceset make`` renders it at the
    default spec with ``size`` and the RenderSettings ``changes``."""
    from faceset.dataset.chunk import RenderSettings, render_chunk
    from faceset.dataset.spec import DatasetSpec

    default = RenderSettings.of(DatasetSpec.parse({}))
    settings = dataclasses.replace(default, size=size, **changes)
    result = render_chunk(asset, list(enumerate(views)), settings)
    out = []
    for row in result.rows:
        encoded = np.frombuffer(result.files[row["file_name"]], np.uint8)
        image = cv2.cvtColor(cv2.imdecode(encoded, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        out.append((image, np.asarray(row["landmarks"], float).reshape(68, 2)))
    return out


def main() -> None:
    from faceset.dataset.reader import open_dataset
    from faceset.model import load_model

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="a bench/realism.py --out")
    parser.add_argument("--persons", help="comma-separated person folders (default: all)")
    parser.add_argument("--views", type=int, default=6)
    parser.add_argument("--sizes", default="128,256,512")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    data = shared_dir() / "data" / "photos-dev"
    folders = person_folders(data, args.persons.split(",") if args.persons else None)
    dataset = open_dataset(args.run / "dataset")
    sources = {r["identity"]: r["source"] for r in dataset.rows(["identity", "source"])}
    refs = references(args.run.parent / "references.npz", folders)
    draws = view_rows(args.views)
    model = load_model("ict")  # the realism bench's model
    table = {c: {s: [] for s in sizes} for c in CONDITIONS}
    for folder in folders:
        name = folder.name
        if name not in sources:
            print(f"{name}: not in the run (skipped)", file=sys.stderr)
            continue
        asset, posed = baked_assets(model, dataset.fit_folder(name), folder / sources[name], name)
        identity = IdentityReference.of(refs[name], sources[name])
        line = []
        for size in sizes:
            scale = size / max(asset.frame_size)
            matched = identity.mean_distance(photo_at_scale(folder / sources[name], scale))
            table["photo"][size].append(matched / identity.base_mean)
            line.append(f"{size}: photo {matched / identity.base_mean:.3f}")
            for condition in CONDITIONS[1:]:
                ratios = []
                drawn = posed if photo_expression(condition) else asset
                views = condition_views(condition, drawn, draws)
                for image, marks in rendered(drawn, views, size, **SETTINGS.get(condition, {})):
                    face = face_at(image, marks)
                    ratios.append(np.nan if face is None else identity.ratio(face[1]))
                table[condition][size].append(float(np.nanmean(ratios)))
                line.append(f"{condition} {np.nanmean(ratios):.3f}")
        print(f"{name}: " + "; ".join(line), flush=True)
    print("\nidentity ratio, mean +- sd over persons (each person: the mean over its views)")
    print("| condition | " + " | ".join(f"{s} px" for s in sizes) + " |")
    print("|---|" + "---:|" * len(sizes))
    for condition, by_size in table.items():
        cells = [f"{np.nanmean(v):.3f} +- {np.nanstd(v):.3f}" for v in by_size.values()]
        print(f"| {condition} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    cv2.setNumThreads(1)
    main()

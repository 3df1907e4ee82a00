"""Pictures of a dataset for a person to look at: ``views.png``, the head with the spec's
camera positions and light directions in 3D (like Fig 5.19), and contact sheets (PNG and
HTML) of a sample of the images with their labels."""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image

from ..atomic import write_text
from ..figures import pyplot, save_figure
from ..geometry.rotation import rotation_matrix
from ..image.io import read_image, write_image
from ..image.sheet import contact_sheet
from ..render.shading import light_vector
from .reader import Dataset
from .views import View


def camera_position(view: View, distance: float) -> np.ndarray:
    """Where the camera sits in the head's frame for a view's head pose: the head turned by
    R seen from +z is the head seen from R^T (0, 0, d)."""
    R = rotation_matrix(view.yaw, view.pitch, view.roll)
    return R.T @ np.array([0.0, 0.0, distance])


MAX_MARKERS = 400  # views.png draws at most this many cameras and lights (one call each)


def _spread(items: list, count: int) -> list:
    """At most ``count`` of ``items``, evenly spread."""
    if len(items) <= count:
        return items
    return [items[int(i)] for i in np.linspace(0, len(items) - 1, count)]


def _shown(shown: list, items: list) -> str:
    return "" if len(shown) == len(items) else f", {len(shown)} drawn"


def plot_views(path: Path, views: list[View], head: np.ndarray) -> None:
    """views.png: the cameras (left) and the lights (right) around the head's vertices."""
    plt = pyplot()
    points = head[:: max(1, len(head) // 3000)]
    centre = points.mean(axis=0)
    radius = float(np.linalg.norm(points - centre, axis=1).max())
    poses = sorted({(v.yaw, v.pitch, v.roll) for v in views})
    lights = sorted({(v.light_azimuth, v.light_elevation) for v in views if not v.as_photographed})
    photographed = " + as photographed" if any(v.as_photographed for v in views) else ""
    fig = plt.figure(figsize=(11, 5.5))
    for i, (title, what) in enumerate(
        (("camera positions", "cameras"), ("light directions", "lights"))
    ):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        p = points - centre
        # x right, z toward the frontal camera (drawn as depth), y up
        ax.scatter(p[:, 0], p[:, 2], p[:, 1], s=0.3, c="0.6", depthshade=False)
        if what == "cameras":
            shown = _spread(poses, MAX_MARKERS)
            c = np.array([camera_position(View(*pose), 2.2 * radius) for pose in shown])
            ax.scatter(c[:, 0], c[:, 2], c[:, 1], color="tab:blue", s=14, depthshade=False)
            ax.set_title(f"{title} ({len(poses)} poses" + _shown(shown, poses) + ")")
        else:
            shown = _spread(lights, MAX_MARKERS)
            d = np.array([light_vector(az, el) for az, el in shown]).reshape(-1, 3) * 2.0 * radius
            if len(d):  # none where every view is lit as photographed
                ax.quiver(
                    d[:, 0],
                    d[:, 2],
                    d[:, 1],
                    -0.5 * d[:, 0],
                    -0.5 * d[:, 2],
                    -0.5 * d[:, 1],
                    color="tab:orange",
                    arrow_length_ratio=0.15,
                )
            ax.set_title(
                f"{title} ({len(lights)} lights" + _shown(shown, lights) + photographed + ")"
            )
        lim = 2.4 * radius
        ax.set(
            xlim=(-lim, lim),
            ylim=(-lim, lim),
            zlim=(-lim, lim),
            xlabel="x (right)",
            ylabel="z (to the frontal camera)",
            zlabel="y (up)",
        )
        ax.view_init(elev=20, azim=-60)
    save_figure(fig, path)


def sample_rows(rows: list[dict], count: int) -> list[dict]:
    """``count`` rows spread evenly over the dataset."""
    if len(rows) <= count:
        return rows
    return [rows[int(i)] for i in np.linspace(0, len(rows) - 1, count)]


def caption(row: dict) -> str:
    return (
        f"{row['identity']} yaw {row['yaw']:+.0f} pitch {row['pitch']:+.0f} "
        f"light {row['light_azimuth']:+.0f}/{row['light_elevation']:+.0f} "
        f"{row['expression']}"
    )


CAPTION_COLUMNS = [
    "file_name",
    "identity",
    "yaw",
    "pitch",
    "light_azimuth",
    "light_elevation",
    "expression",
]


def _decoded(data: bytes) -> np.ndarray:
    """One of the run's own encoded images as RGB uint8."""
    with Image.open(io.BytesIO(data)) as image:
        return np.asarray(image.convert("RGB"))


def _data_uri(data: bytes, name: str) -> str:
    kind = "jpeg" if name.lower().endswith((".jpg", ".jpeg")) else "png"
    return f"data:image/{kind};base64,{base64.b64encode(data).decode()}"


def write_contact_sheets(
    dataset: Dataset,
    count: int = 48,
    read: Callable[[list[str]], dict[str, bytes]] | None = None,
) -> None:
    """contact_sheet.png (captioned) and contact_sheet.html (in the dataset's folder) of a
    sample of its images: the files named by ``file_name``, or, with ``read`` (file names ->
    encoded images: a dataset without image files), those bytes, embedded in the page."""
    out = dataset.root
    rows = dataset.rows(CAPTION_COLUMNS)
    chosen = sample_rows(rows, count)
    if not chosen:
        return
    names = [r["file_name"] for r in chosen]
    if read is None:
        images = [read_image(dataset.image_path(n)) for n in names]
        sources = [html.escape(n) for n in names]
    else:
        data = read(names)
        images = [_decoded(data[n]) for n in names]
        sources = [_data_uri(data[n], n) for n in names]
    images = [i.astype(np.float32) / 255.0 for i in images]
    sheet = contact_sheet(images, columns=8, captions=[caption(r) for r in chosen])
    write_image(out / "contact_sheet.png", sheet)
    cells = "\n".join(
        f'<figure><img src="{src}" alt=""><figcaption>'
        f"{html.escape(caption(r))}</figcaption></figure>"
        for r, src in zip(chosen, sources, strict=True)
    )
    write_text(
        out / "contact_sheet.html",
        f"""<!doctype html>
<html><head><meta charset="utf-8"><title>faceset dataset</title>
<style>body{{font-family:sans-serif;margin:1em}} main{{display:flex;flex-wrap:wrap;gap:8px}}
figure{{margin:0;width:160px}} img{{width:160px;height:auto;image-rendering:auto}}
figcaption{{font-size:11px;color:#444}}</style></head>
<body><h1>faceset: {len(rows)} images</h1><p>A sample of {len(chosen)}; labels in
images/metadata.csv and manifest.parquet.</p><main>
{cells}
</main></body></html>
""",
    )

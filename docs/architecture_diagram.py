"""Draw docs/architecture.png: the data flow from a photo to a dataset (docs/architecture.md).

Run from the repository root: ``python docs/architecture_diagram.py``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

OUT = Path(__file__).with_name("architecture.png")

# (key, x, y, title, package, product) in axes units; columns left to right
BOXES = [
    ("photo", 0.07, 0.86, "photo", "", "RGB image"),
    ("detect", 0.07, 0.68, "detect + landmarks", "image/", "box, 68 points"),
    ("model", 0.07, 0.46, "morphable model", "model/", "MorphableModel"),
    ("fit", 0.33, 0.68, "fit (stages I-III)", "fitting/", "FitResult: fit.json, fit.npz"),
    ("texture", 0.33, 0.46, "texture", "texture/", "FaceTexture: albedo, opacity"),
    ("asset", 0.33, 0.24, "face asset", "dataset/asset.py", "face_asset.npz (versioned)"),
    ("spec", 0.60, 0.86, "spec", "dataset/spec.py, views.py", "views: poses x lights x expr."),
    ("chunk", 0.60, 0.46, "render chunks", "dataset/chunk.py, render/", "images, maps, labels"),
    ("engines", 0.60, 0.68, "engines", "dataset/engines.py", "in process, workers, Ray"),
    ("writer", 0.60, 0.24, "writer", "dataset/writer.py", "OUT/: images, manifest, fits/"),
    ("reader", 0.87, 0.24, "reader", "dataset/reader.py", "open_dataset(OUT)"),
    ("users", 0.87, 0.46, "validate, web, plots", "validate/, web/, plot.py", "reports, gallery"),
]
ARROWS = [
    ("photo", "detect"),
    ("detect", "fit"),
    ("model", "fit"),
    ("fit", "texture"),
    ("texture", "asset"),
    ("asset", "engines"),
    ("spec", "engines"),
    ("engines", "chunk"),
    ("chunk", "writer"),
    ("writer", "reader"),
    ("reader", "users"),
]
WIDTH, HEIGHT = 0.21, 0.13  # a box's size; x, y above are its left edge + 0.06 and centre
PAD = 0.012  # arrows stop this far outside a box


def edge_point(centre, towards):
    """Where the line from a box's ``centre`` to ``towards`` leaves the box (padded)."""
    (cx, cy), (tx, ty) = centre, towards
    dx, dy = tx - cx, ty - cy
    t = min(
        (WIDTH / 2 + PAD) / abs(dx) if dx else float("inf"),
        (HEIGHT / 2 + PAD) / abs(dy) if dy else float("inf"),
    )
    return cx + t * dx, cy + t * dy


def main() -> None:
    fig, ax = plt.subplots(figsize=(13, 7))
    ax.set_axis_off()
    ax.set_xlim(-0.02, 1.06)
    ax.set_ylim(0.1, 0.96)
    centre = {}
    for key, x, y, title, package, product in BOXES:
        centre[key] = (x - 0.06 + WIDTH / 2, y)
        ax.add_patch(
            FancyBboxPatch(
                (x - 0.06, y - HEIGHT / 2),
                WIDTH,
                HEIGHT,
                boxstyle="round,pad=0.01",
                facecolor="#eef3fb" if package else "#f6f6f6",
                edgecolor="#4a6fa5",
            )
        )
        cx = centre[key][0]
        ax.text(cx, y + 0.035, title, ha="center", va="center", fontsize=11, weight="bold")
        ax.text(cx, y, package, ha="center", va="center", fontsize=9, family="monospace")
        ax.text(cx, y - 0.035, product, ha="center", va="center", fontsize=9, color="#444")
    for a, b in ARROWS:
        ax.annotate(
            "",
            xy=edge_point(centre[b], centre[a]),
            xytext=edge_point(centre[a], centre[b]),
            arrowprops=dict(arrowstyle="-|>", color="#333", shrinkA=0, shrinkB=0, linewidth=1.2),
        )
    ax.set_title("faceset: from one photo to a labelled dataset", fontsize=13)
    fig.savefig(OUT, dpi=100, bbox_inches="tight")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()

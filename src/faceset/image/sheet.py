"""Contact sheets: many images in one grid, for a person to look at."""

from __future__ import annotations

import numpy as np


def contact_sheet(
    images: list[np.ndarray], columns: int | None = None, gap: int = 2, fill: float = 1.0
) -> np.ndarray:
    """Tile equally sized float RGB images into a grid (row-major), ``gap`` pixels apart."""
    if not images:
        raise ValueError("a contact sheet needs at least one image")
    h, w = images[0].shape[:2]
    columns = columns or int(np.ceil(np.sqrt(len(images))))
    rows = int(np.ceil(len(images) / columns))
    sheet = np.full(
        (rows * h + (rows - 1) * gap, columns * w + (columns - 1) * gap, 3), fill, np.float32
    )
    for i, image in enumerate(images):
        r, c = divmod(i, columns)
        sheet[r * (h + gap) : r * (h + gap) + h, c * (w + gap) : c * (w + gap) + w] = image[
            :, :, :3
        ]
    return sheet

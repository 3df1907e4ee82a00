"""Contact sheets: many images in one grid, for a person to look at."""

from __future__ import annotations

import numpy as np


def contact_sheet(
    images: list[np.ndarray], columns: int | None = None, gap: int = 2, fill: float = 1.0
) -> np.ndarray:
    """Tile float RGB images into a grid (row-major), ``gap`` pixels apart; each in a cell of
    the largest image's size, centred (the images of a dataset framed by each photo's own
    frame differ in size)."""
    if not images:
        raise ValueError("a contact sheet needs at least one image")
    h = max(image.shape[0] for image in images)
    w = max(image.shape[1] for image in images)
    columns = columns or int(np.ceil(np.sqrt(len(images))))
    rows = int(np.ceil(len(images) / columns))
    sheet = np.full(
        (rows * h + (rows - 1) * gap, columns * w + (columns - 1) * gap, 3), fill, np.float32
    )
    for i, image in enumerate(images):
        r, c = divmod(i, columns)
        ih, iw = image.shape[:2]
        y, x = r * (h + gap) + (h - ih) // 2, c * (w + gap) + (w - iw) // 2
        sheet[y : y + ih, x : x + iw] = image[:, :, :3]
    return sheet

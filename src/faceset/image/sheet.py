"""Contact sheets: many images in one grid, for a person to look at."""

from __future__ import annotations

import cv2
import numpy as np

CAPTION_SCALE = 0.3  # OpenCV Hershey font scale of a caption line (about 7 pixels high)
CAPTION_LINE = 10  # pixels a caption line takes below its image


def contact_sheet(
    images: list[np.ndarray],
    columns: int | None = None,
    gap: int = 2,
    fill: float = 1.0,
    captions: list[str] | None = None,
) -> np.ndarray:
    """Tile float RGB images into a grid (row-major), ``gap`` pixels apart; each in a cell of
    the largest image's size, centred (the images of a dataset framed by each photo's own
    frame differ in size); ``captions`` are written below each image in dark grey, broken
    into lines at spaces to the cell's width."""
    if not images:
        raise ValueError("a contact sheet needs at least one image")
    h = max(image.shape[0] for image in images)
    w = max(image.shape[1] for image in images)
    lines = [_wrap(c, w) for c in captions] if captions else []
    band = CAPTION_LINE * max((len(t) for t in lines), default=0)
    columns = columns or int(np.ceil(np.sqrt(len(images))))
    rows = int(np.ceil(len(images) / columns))
    cell = h + band
    sheet = np.full(
        (rows * cell + (rows - 1) * gap, columns * w + (columns - 1) * gap, 3), fill, np.float32
    )
    for i, image in enumerate(images):
        r, c = divmod(i, columns)
        ih, iw = image.shape[:2]
        y, x = r * (cell + gap) + (h - ih) // 2, c * (w + gap) + (w - iw) // 2
        sheet[y : y + ih, x : x + iw] = image[:, :, :3]
    if not lines:
        return sheet
    text = np.clip(np.rint(sheet * 255), 0, 255).astype(np.uint8)  # OpenCV draws on 8 bits
    for i, caption_lines in enumerate(lines):
        r, c = divmod(i, columns)
        for k, line in enumerate(caption_lines):
            origin = (c * (w + gap) + 1, r * (cell + gap) + h + CAPTION_LINE * (k + 1) - 2)
            cv2.putText(
                text,
                line,
                origin,
                cv2.FONT_HERSHEY_SIMPLEX,
                CAPTION_SCALE,
                (51, 51, 51),
                1,
                cv2.LINE_AA,
            )
    return text.astype(np.float32) / 255.0


def _wrap(text: str, width: int) -> list[str]:
    """Words of ``text`` in lines no wider than ``width`` pixels (a longer word alone)."""
    lines: list[str] = []
    for word in text.split():
        trial = f"{lines[-1]} {word}" if lines else word
        fits = cv2.getTextSize(trial, cv2.FONT_HERSHEY_SIMPLEX, CAPTION_SCALE, 1)[0][0] <= width
        if lines and fits:
            lines[-1] = trial
        else:
            lines.append(word)
    return lines

"""How close the textured face, re-rendered at the fitted pose and light, comes to the photo:
PSNR and SSIM inside the face mask (the dissertation's "insignificant difference between the
input image and the 2D face image projected by the 3D model")."""

from __future__ import annotations

import numpy as np

from ..geometry.projection import view
from ..geometry.window import ImageWindow
from ..image.detect import NoFaceError
from ..image.face_mask import face_mask
from ..image.identity import descriptor_distance, face_descriptor
from ..image.io import to_float, to_uint8
from ..image.quality import WINDOW_RADIUS, psnr, ssim
from ..image.working import find_face_working, landmarks_working
from ..model.morphable import MorphableModel
from ..render import make_renderer
from ..scene import Scene
from .extract import FaceTexture
from .mouth import model_cavity

RENDER_MARGIN = 2  # px around the projected vertices: the re-rendered window holds every edge
BAND_PIXELS = 1 << 19  # photo pixels of one band of the re-render (four samples each)
DETECT_MARGIN = 0.25  # of the head's extent: the window the re-render's face is detected in


def rerender(
    model: MorphableModel, vertices: np.ndarray, scene: Scene, maps: FaceTexture, photo: np.ndarray
) -> tuple[ImageWindow, np.ndarray]:
    """The albedo-textured face under the fitted scene (with the texture's light scale),
    composited over the photo (RGB uint8 or float in [0, 1]), in the window of the photo that
    the face covers (outside it the re-render is the photo): the window and its float32
    image. The window is drawn in bands of at most ``BAND_PIXELS`` pixels, each by a camera
    whose principal point is moved to the band, so that the supersampled buffers stay small
    whatever the photo's size (each pixel is drawn from its own samples alone: the same
    pixels as one render of the window)."""
    surfaces = model.surfaces()
    window = _head_window(model, vertices, scene, photo.shape[:2], 0.0)
    # the mouth's interior lit through its opening, as the views light it (render/cavity.py)
    cavity = model_cavity(surfaces)[surfaces.triangles]
    renderer = make_renderer(surfaces.triangles, maps.texels.corner_uv, cavity=cavity)
    posed = vertices[model.surface_indices()]
    image = np.empty((window.y1 - window.y0, window.x1 - window.x0, 3), np.float32)
    rows = max(1, BAND_PIXELS // (window.x1 - window.x0))
    for y0 in range(window.y0, window.y1, rows):
        band = ImageWindow(window.x0, y0, window.x1, min(window.y1, y0 + rows), 1.0)
        out = renderer.render(
            posed,
            scene.replace(lighting=maps.lighting, camera=band.camera(scene.camera)),
            texture=maps.albedo,
            supersample=2,
            background=to_float(band.photo(photo)),
        )
        image[band.y0 - window.y0 : band.y1 - window.y0] = out.image
    return window, image


def _head_window(model, vertices, scene, shape, margin_share: float) -> ImageWindow:
    """The window of the photo the fitted head covers, with ``margin_share`` of its extent
    around it (at least RENDER_MARGIN px)."""
    xy = view(vertices[model.surface_indices()], scene.pose, scene.camera).xy
    extent = float(np.nanmax(np.ptp(xy, axis=0))) if len(xy) else 0.0
    return ImageWindow.around(xy, shape, max(RENDER_MARGIN, int(margin_share * extent)))


def _compared_box(window: ImageWindow, mask: np.ndarray) -> tuple[int, int, int, int]:
    """(y0, x0, y1, x1): the box of the photo holding ``window`` and the pixels of ``mask``
    with SSIM's window radius around them (image/quality.py), within the photo."""
    y0, x0, y1, x1 = window.y0, window.x0, window.y1, window.x1
    if mask.any():
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        y0, x0 = min(y0, rows[0] - WINDOW_RADIUS), min(x0, cols[0] - WINDOW_RADIUS)
        y1, x1 = max(y1, rows[-1] + WINDOW_RADIUS + 1), max(x1, cols[-1] + WINDOW_RADIUS + 1)
    height, width = mask.shape
    return max(0, y0), max(0, x0), min(height, y1), min(width, x1)


def _rerendered_landmarks(image8, model, vertices, scene) -> np.ndarray | None:
    """dlib's landmarks of the re-rendered face, detected in the window around the head (not
    in the whole photo: faster, and never another face of the photo) on its working copy and
    marked at full resolution (image/working.py); None when none is found."""
    window = _head_window(model, vertices, scene, image8.shape[:2], DETECT_MARGIN)
    crop = np.ascontiguousarray(image8[window.y0 : window.y1, window.x0 : window.x1])
    try:
        found = landmarks_working(crop, find_face_working(crop).box)
    except NoFaceError:
        return None
    return None if found is None else found + (window.x0, window.y0)


def photo_descriptor(photo: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
    """dlib's descriptor of the photo's own face (RGB uint8 or float in [0, 1]) at its
    ``landmarks``: what :func:`fidelity` compares the re-render's with."""
    return face_descriptor(to_uint8(photo), landmarks)


def fidelity(
    photo: np.ndarray,
    model: MorphableModel,
    vertices: np.ndarray,
    scene: Scene,
    maps: FaceTexture,
    landmarks: np.ndarray,
    own_descriptor: np.ndarray | None = None,
) -> dict:
    """PSNR (dB) and SSIM of the re-render against the photo inside the face mask, and the
    round-trip identity distance: dlib's descriptor of the re-render (its own landmarks,
    found around the head, or the photo's where none are found) against the photo's
    (``own_descriptor``: :func:`photo_descriptor` of this photo and ``landmarks``, made for an
    earlier fit of them; made here where None).

    Where glasses were found, their frame's pixels are left out of the PSNR and SSIM mask (the
    texture keeps them off the skin on purpose); the identity distance sees the whole face, so
    it counts what removing the frame costs, and ``glasses`` records the detection."""
    window, drawn = rerender(model, vertices, scene, maps, photo)
    mask = face_mask(landmarks, photo.shape[:2])
    frames = maps.glasses
    if frames is not None and frames.detected:
        mask = mask & ~frames.mask
    photo8 = to_uint8(photo)
    image8 = photo8.copy()
    image8[window.y0 : window.y1, window.x0 : window.x1] = to_uint8(drawn)
    render_landmarks = _rerendered_landmarks(image8, model, vertices, scene)
    if render_landmarks is None:
        render_landmarks = landmarks
    if own_descriptor is None:
        own_descriptor = photo_descriptor(photo8, landmarks)
    identity = descriptor_distance(own_descriptor, face_descriptor(image8, render_landmarks))
    # the PSNR and SSIM on the part of the photo that holds the re-rendered window and the
    # mask with SSIM's window around it (outside, the re-render is the photo): the same values
    # as over the whole photo, without its float copies
    y0, x0, y1, x1 = _compared_box(window, mask)
    seen = to_float(photo[y0:y1, x0:x1])
    image = np.array(seen, dtype=drawn.dtype)
    image[window.y0 - y0 : window.y1 - y0, window.x0 - x0 : window.x1 - x0] = drawn
    part = mask[y0:y1, x0:x1]
    out = {
        "psnr": psnr(image, seen, part),
        "ssim": ssim(image, seen, part),
        "identity_distance": identity,
        "mask_pixels": int(mask.sum()),
    }
    if frames is not None:
        out["glasses"] = {
            "detected": bool(frames.detected),
            "score": float(frames.score),
            "rim_score": float(frames.rim_score),
            "frame_pixels": int(frames.mask.sum()),
        }
    return out

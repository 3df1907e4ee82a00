"""How close the textured face, re-rendered at the fitted pose and light, comes to the photo:
PSNR and SSIM inside the face mask (the dissertation's "insignificant difference between the
input image and the 2D face image projected by the 3D model")."""

from __future__ import annotations

import numpy as np

from ..fitting.appearance import face_mask
from ..geometry.projection import view
from ..geometry.window import ImageWindow
from ..image.detect import NoFaceError, find_face
from ..image.identity import descriptor_distance, face_descriptor
from ..image.io import to_uint8
from ..image.landmarks import predict_landmarks
from ..image.quality import psnr, ssim
from ..model.morphable import MorphableModel
from ..render import MeshRenderer
from ..scene import Scene
from .extract import FaceTexture

RENDER_MARGIN = 2  # px around the projected vertices: the re-rendered window holds every edge


def rerender(
    model: MorphableModel, vertices: np.ndarray, scene: Scene, maps: FaceTexture, photo: np.ndarray
) -> np.ndarray:
    """The albedo-textured face under the fitted scene (with the texture's light scale),
    composited over the photo. Only the window of the photo that the face covers is rendered
    (its camera's principal point moved to the window); the rest is the photo."""
    surfaces = model.surfaces()
    keep = vertices[model.surface_indices()]
    xy = view(keep, scene.pose, scene.camera).xy
    window = ImageWindow.around(xy, photo.shape[:2], RENDER_MARGIN)
    out = MeshRenderer(surfaces.triangles, maps.texels.corner_uv).render(
        keep,
        scene.replace(lighting=maps.lighting, camera=window.camera(scene.camera)),
        texture=maps.albedo,
        supersample=2,
        background=window.photo(photo),
    )
    image = np.array(photo, dtype=out.image.dtype)
    image[window.y0 : window.y1, window.x0 : window.x1] = out.image
    return image


def fidelity(
    photo: np.ndarray,
    model: MorphableModel,
    vertices: np.ndarray,
    scene: Scene,
    maps: FaceTexture,
    landmarks: np.ndarray,
) -> dict:
    """PSNR (dB) and SSIM of the re-render against the photo inside the face mask, and the
    round-trip identity distance: dlib's descriptor of the re-render (its own landmarks, or
    the photo's where none are found) against the photo's.

    Where glasses were found, their frame's pixels are left out of the PSNR and SSIM mask (the
    texture keeps them off the skin on purpose); the identity distance sees the whole face, so
    it counts what removing the frame costs, and ``glasses`` records the detection."""
    photo = photo.astype(np.float32) / 255.0 if photo.dtype == np.uint8 else photo
    image = rerender(model, vertices, scene, maps, photo)
    mask = face_mask(landmarks, photo.shape[:2])
    frames = maps.glasses
    if frames is not None and frames.detected:
        mask = mask & ~frames.mask
    photo8, image8 = to_uint8(photo), to_uint8(image)
    try:
        render_landmarks = predict_landmarks(image8, find_face(image8).box)
    except NoFaceError:
        render_landmarks = landmarks
    identity = descriptor_distance(
        face_descriptor(photo8, landmarks), face_descriptor(image8, render_landmarks)
    )
    out = {
        "psnr": psnr(image, photo, mask),
        "ssim": ssim(image, photo, mask),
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

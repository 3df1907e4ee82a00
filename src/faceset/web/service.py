"""What the page's buttons do, as plain functions on the data store: take an upload, find and
correct landmarks, fit in the background, render previews, make datasets in the background."""

from __future__ import annotations

import threading
import time
import traceback
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..dataset.asset import ASSET_FILE, FaceAsset
from ..dataset.chunk import (
    NeckPlane,
    RenderSettings,
    carried_texture,
    meshed_photo,
    room_behind,
    turned_frame,
)
from ..dataset.reader import open_dataset
from ..dataset.spec import DatasetSpec
from ..dataset.views import View
from ..errors import FacesetError, ParameterError
from ..image.detect import FaceBox, NoFaceError
from ..image.io import encode_image, read_image, write_image
from ..image.landmarks import read_landmarks, write_landmarks
from ..image.registry import landmarker
from ..image.working import find_face_working, landmarks_working
from ..model.morphable import MorphableModel
from ..render import Renderer, make_renderer, over
from ..render.composite import drawn_over_room
from .store import DataStore, NotFoundError, new_id

MAX_UPLOAD = 25 * 1024 * 1024
MAX_JOBS_WAITING = 4  # jobs queued or running at once; more are refused (429)
PREVIEW_SIZE = 256
# the preview lights, shadows and poses a view as `faceset make` does with the default spec
PREVIEW_SETTINGS = replace(RenderSettings.of(DatasetSpec.parse({})), size=PREVIEW_SIZE)
PREVIEW_EXPRESSIONS = ("smile", "open_mouth", "blink", "raised_brows")
DETECTOR, LANDMARKER = "hog", "dlib"  # the page's first landmarks (the user drags them after)


class BusyError(FacesetError):
    """The job queue is full (the server answers 429)."""


class Service:
    def __init__(self, store: DataStore, model: MorphableModel):
        self.store = store
        self.model = model
        self.pool = ThreadPoolExecutor(max_workers=1)  # one heavy job at a time (2 cores)
        # per fitted photo: its asset, renderer, and the photo's frame at the preview's size
        self._renderers: dict[str, tuple[FaceAsset, Renderer, np.ndarray]] = {}
        self._lock = threading.Lock()
        self._queue_lock = threading.Lock()
        self._waiting = 0  # jobs submitted and not finished
        store.mark_interrupted()

    # -- photos and landmarks ------------------------------------------------------------------

    def add_photo(self, data: bytes, filename: str) -> dict:
        """Decode an upload (only as an image), store it and find its faces and landmarks."""
        if len(data) > MAX_UPLOAD:
            raise ParameterError(f"the upload is larger than {MAX_UPLOAD // 2**20} MB")
        if not data:
            raise ParameterError("the upload is empty")
        photo_id, folder = self.store.new_photo_dir()
        raw = folder / "upload.bin"
        raw.write_bytes(data)
        try:
            rgb = read_image(raw)
        except FacesetError as exc:
            import shutil

            shutil.rmtree(folder, ignore_errors=True)
            raise FacesetError(str(exc).replace(str(raw), repr(filename))) from None
        raw.unlink()
        write_image(folder / "photo.png", rgb)
        self.store.prune_unused_photos()
        faces = [{"x": b.x, "y": b.y, "width": b.width, "height": b.height} for b in _faces(rgb)]
        record = {
            "id": photo_id,
            "name": Path(filename).name[:200],
            "width": rgb.shape[1],
            "height": rgb.shape[0],
            "faces": faces,
            "face": None,
            "landmarks": None,
            "message": None,
        }
        self.store.save_photo(photo_id, record)
        if faces:
            return self.choose_face(photo_id, 0)
        record["message"] = (
            "no face found: upload a landmark file (.json, .csv, .pts) to place the 68 points"
        )
        self.store.save_photo(photo_id, record)
        return record

    def image_path(self, photo_id: str) -> Path:
        return self.store.photo_dir(photo_id) / "photo.png"

    def choose_face(self, photo_id: str, index: int) -> dict:
        record = self.store.photo(photo_id)
        if not 0 <= index < len(record["faces"]):
            raise ParameterError(f"face {index}: the photo has {len(record['faces'])} face(s)")
        box = FaceBox(**record["faces"][index])
        marks = landmarks_working(
            read_image(self.image_path(photo_id)), box, landmarker(LANDMARKER)
        )
        record.update(face=index, landmarks=np.round(marks, 2).tolist(), message=None)
        if len(record["faces"]) > 1:
            record["message"] = (
                f"{len(record['faces'])} faces found; using number {index} (pick another above)"
            )
        self.store.save_photo(photo_id, record)
        return record

    def set_landmarks(self, photo_id: str, points) -> dict:
        marks = np.asarray(points, dtype=float)
        if marks.shape != (68, 2) or not np.isfinite(marks).all():
            raise ParameterError("landmarks must be 68 finite (x, y) points")
        record = self.store.photo(photo_id)
        record.update(landmarks=np.round(marks, 2).tolist(), message=None)
        self.store.save_photo(photo_id, record)
        return record

    def upload_landmarks(self, photo_id: str, data: bytes, filename: str) -> dict:
        suffix = Path(filename).suffix.lower()
        if suffix not in (".json", ".csv", ".pts"):
            raise ParameterError("landmark files are .json, .csv or .pts")
        folder = self.store.photo_dir(photo_id)
        path = folder / f"upload{suffix}"
        path.write_bytes(data[:MAX_UPLOAD])
        try:
            marks = read_landmarks(path)
        finally:
            path.unlink(missing_ok=True)
        return self.set_landmarks(photo_id, marks)

    def landmarks_file(self, photo_id: str, fmt: str) -> Path:
        if fmt not in ("json", "csv", "pts"):
            raise NotFoundError("no such landmark format")
        record = self.store.photo(photo_id)
        if record["landmarks"] is None:
            raise ParameterError("this photo has no landmarks yet")
        path = self.store.photo_dir(photo_id) / f"landmarks.{fmt}"
        write_landmarks(path, np.array(record["landmarks"]))
        return path

    # -- jobs ----------------------------------------------------------------------------------

    def _new_job(self, kind: str, photo_id: str, **extra) -> dict:
        return {
            "id": new_id(),
            "kind": kind,
            "photo": photo_id,
            "status": "queued",
            "created": time.time(),
            "progress": {},
            "error": None,
            "result": None,
            **extra,
        }

    def _submit(self, job: dict, work) -> None:
        """Queue ``job``, or refuse it when ``MAX_JOBS_WAITING`` are queued or running."""
        with self._queue_lock:
            if self._waiting >= MAX_JOBS_WAITING:
                raise BusyError(
                    f"{self._waiting} jobs are queued or running (at most {MAX_JOBS_WAITING}); "
                    "try again when one has finished"
                )
            self._waiting += 1
        self.store.save_job(job)
        self.pool.submit(self._run, job, work)

    def _run(self, job: dict, work) -> None:
        try:
            self._work(job, work)
        finally:
            with self._queue_lock:
                self._waiting -= 1

    def _work(self, job: dict, work) -> None:
        job["status"] = "running"
        self.store.save_job(job)
        try:
            job["result"] = work(job)
            job["status"] = "done"
        except FacesetError as exc:
            job.update(status="failed", error=str(exc))
        except Exception as exc:  # noqa: BLE001  (a job must end with a readable message)
            traceback.print_exc()
            job.update(status="failed", error=f"internal error: {type(exc).__name__}: {exc}")
        self.store.save_job(job)

    def start_fit(self, photo_id: str, optimizer: str = "de+lm") -> dict:
        record = self.store.photo(photo_id)
        if record["landmarks"] is None:
            raise ParameterError("place the landmarks first (no face was found)")
        job = self._new_job("fit", photo_id, optimizer=optimizer)
        self._submit(job, self._fit)
        return job

    def _fit(self, job: dict) -> dict:
        from .. import reconstruct as rc
        from ..fitting.pipeline import FitOptions

        photo_id = job["photo"]
        record = self.store.photo(photo_id)
        curve = job["progress"].setdefault("curve", [])

        def progress(stage, step, cost):
            curve.append([stage, step, float(cost)])
            job["progress"]["stage"] = stage
            if len(curve) % 5 == 0:
                self.store.save_job(job)

        observation = rc.observe(self.image_path(photo_id), landmarks=np.array(record["landmarks"]))
        result = rc.fit(
            observation, self.model, FitOptions(optimizer=job["optimizer"]), progress=progress
        )
        result = rc.bake(
            rc.texture(result),
            identity="photo",
            source=record["name"],
            blendshapes=self._preview_blendshapes(),
            framing=2.0,
        )
        folder = self.store.photo_dir(photo_id) / "fit"
        result.save(folder)
        with self._lock:
            self._renderers.pop(photo_id, None)
        p = result.pose
        fidelity = (self.store.read(folder / "fit.json")).get("fidelity", {})
        return {
            "yaw": p.yaw,
            "pitch": p.pitch,
            "roll": p.roll,
            "nme": result.nme,
            "psnr": fidelity.get("psnr"),
            "ssim": fidelity.get("ssim"),
            "seconds": result.seconds,
            "messages": result.messages,
        }

    def fit_file(self, photo_id: str, name: str) -> Path:
        if name not in ("overlay.png", "face.glb", "learning_curve.png"):
            raise NotFoundError("no such fit file")
        path = self.store.photo_dir(photo_id) / "fit" / name
        if not path.is_file():
            raise NotFoundError("this photo is not fitted yet")
        return path

    # -- preview -------------------------------------------------------------------------------

    def _preview_blendshapes(self) -> list[str]:
        names = {k for e in PREVIEW_EXPRESSIONS for k in self.model.data.presets[e]}
        return sorted(n for n in names if n in self.model.expression_names)

    def preview_expressions(self) -> list[str]:
        have = set(self.model.expression_names)
        return [e for e in PREVIEW_EXPRESSIONS if set(self.model.data.presets[e]) <= have]

    def preview(self, photo_id: str, view: dict) -> bytes:
        """A 256 x 256 PNG of the fitted face under ``view`` (yaw, pitch, roll,
        light_azimuth, light_elevation, expressions: {preset: weight}, shadows: bool), lit
        and shadowed as ``faceset make`` renders the view with the default spec
        (``PREVIEW_SETTINGS``): without a light (None or absent) by the photo's fitted light,
        without ``shadows`` (None or absent) with shadows only under a given light."""
        with self._lock:
            if photo_id not in self._renderers:
                path = self.store.photo_dir(photo_id) / "fit" / ASSET_FILE
                if not path.is_file():
                    raise ParameterError("fit the photo first")
                asset = FaceAsset.load(path)
                renderer = make_renderer(asset.triangles, asset.corner_uv)
                frame = asset.original_at(PREVIEW_SIZE)
                self._renderers[photo_id] = (asset, renderer, frame)
            asset, renderer, frame = self._renderers[photo_id]
        weights: dict[str, float] = {}
        for name, w in (view.get("expressions") or {}).items():
            if name not in self.preview_expressions():
                raise ParameterError(f"unknown preview expression {name!r}")
            for k, v in self.model.data.presets[name].items():
                weights[k] = weights.get(k, 0.0) + float(w) * v
        angles = {k: float(view.get(k) or 0.0) for k in ("yaw", "pitch", "roll")}
        for k in ("light_azimuth", "light_elevation"):
            angles[k] = None if view.get(k) is None else float(view[k])
        v = View(**angles)
        settings = PREVIEW_SETTINGS
        if view.get("shadows") is not None:
            settings = replace(settings, shadows=bool(view["shadows"]))
        camera = asset.camera(settings.size)
        scene = settings.scene(asset, v, camera)
        vertices = asset.vertices(weights)[asset.keep]
        # the photo's frame meshed on the head as in a dataset, on the neutral head: a dataset
        # meshes it per expression, which would more than double an expression slider's step
        room = asset.plate_at(PREVIEW_SIZE)  # what the head uncovers at a frame edge
        meshed = meshed_photo(asset, camera, camera, ())
        behind, matte = turned_frame(meshed, scene.pose, frame, room, True)
        texture = asset.texture_over("original")
        if texture.shape[2] < 4:  # an asset without the opacity: the head drawn whole
            out = renderer.render(vertices, scene, texture=texture, background=behind)
            return encode_image(out.image, ".png")
        # the head with its opacity, drawn whole over the room the turned frame uncovers
        # behind it (dataset/chunk.py render_chunk: one render with the floored opacity)
        out = renderer.render(vertices, scene, texture=carried_texture(asset, "original", False))
        neck = NeckPlane.of(asset.vertices(weights), asset.contour.fixed)
        share = room_behind(
            matte if meshed.head is not None else None, neck, out.raster.depth, scene, camera
        )
        image, alpha = drawn_over_room(out.image, out.alpha, share)
        return encode_image(over(image, alpha, behind), ".png")

    # -- datasets ------------------------------------------------------------------------------

    def start_dataset(self, photo_id: str, spec: dict) -> dict:
        record = self.store.photo(photo_id)
        if record["landmarks"] is None:
            raise ParameterError("place the landmarks first (no face was found)")
        parsed = DatasetSpec.parse({**spec, "model": None})
        for expression in parsed.expressions:
            expression.check(self.model.expression_names)
        job = self._new_job("dataset", photo_id, spec=parsed.data)
        self._submit(job, self._dataset)
        return job

    def resume(self, job_id: str) -> dict:
        job = self.store.job(job_id)
        if job["kind"] != "dataset" or job["status"] not in ("interrupted", "failed"):
            raise ParameterError("only an interrupted or failed dataset job can be resumed")
        job.update(status="queued", error=None)
        self._submit(job, self._dataset)
        return job

    def _dataset(self, job: dict) -> dict:
        from ..dataset.make import make_dataset

        photo_id = job["photo"]
        record = self.store.photo(photo_id)
        folder = self.store.job_dir(job["id"])
        source = folder / "input" / "photo.png"
        source.parent.mkdir(exist_ok=True)
        source.write_bytes(self.image_path(photo_id).read_bytes())
        write_landmarks(source.with_suffix(".json"), np.array(record["landmarks"]))

        def steps(step, stage):  # before the first image: the fit's step and stage
            job["progress"] = {"stage": step, "step": stage}
            self.store.save_job(job)

        def progress(done, total):
            job["progress"] = {"stage": "rendering", "done": done, "total": total}
            self.store.save_job(job)

        steps("starting", "")

        report = make_dataset(
            source,
            folder / "dataset",
            DatasetSpec.parse(job["spec"]),
            self.model,
            identity="person",
            quiet=True,
            progress=progress,
            steps=steps,
        )
        return {"images": report.images, "seconds": report.seconds}

    def _finished_dataset(self, job_id: str) -> Path:
        job = self.store.job(job_id)
        if job["kind"] != "dataset" or job["status"] != "done":
            raise ParameterError("this dataset is not finished")
        return self.store.job_dir(job_id) / "dataset"

    def gallery(self, job_id: str, filters: dict) -> list[dict]:
        out = self._finished_dataset(job_id)
        columns = [
            "index",
            "yaw",
            "pitch",
            "roll",
            "light_azimuth",
            "light_elevation",
            "expression",
        ]
        rows = open_dataset(out).rows(columns)
        for key, value in filters.items():
            if value is None:
                continue
            if key == "expression":
                rows = [r for r in rows if r[key] == value]
            else:
                rows = [r for r in rows if abs(r[key] - float(value)) < 1e-6]
        return rows

    def dataset_image(self, job_id: str, index: int) -> Path:
        out = self._finished_dataset(job_id)
        path = open_dataset(out).image_of(index)
        if path is None:
            raise NotFoundError("no such image")
        return path

    def dataset_zip(self, job_id: str) -> Path:
        out = self._finished_dataset(job_id)
        path = self.store.job_dir(job_id) / "dataset.zip"
        if not path.is_file():
            from ..atomic import atomic_path

            with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED) as z:
                for file in self.store.regular_files(out):
                    relative = file.relative_to(out)
                    if not relative.parts[0].startswith("."):
                        z.write(file, Path("dataset") / relative)
        return path


def _faces(rgb: np.ndarray):
    """Every face found (largest first), with the fit's fallbacks for tight crops."""
    try:
        return list(find_face_working(rgb, DETECTOR).candidates)
    except NoFaceError:
        return []

"""The HTTP API and the page (FastAPI). Routes take server-made ids and numbers only, never a
path; every failure answers ``{"error": "one readable line"}``. Requests are admitted by
:mod:`faceset.web.guard` (Host, Origin, session token, body size per route); whatever decodes,
parses or computes runs in the thread pool, never on the event loop, so a heavy request never
stalls a cheap one."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from fastapi import FastAPI, File, Request, UploadFile
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException

from ..errors import FacesetError
from ..model.morphable import MorphableModel
from .guard import MB, Guard, HostPolicy, new_token
from .service import MAX_UPLOAD, BusyError, Service
from .store import DataStore, NotFoundError

STATIC = Path(__file__).parent / "static"


class Landmarks(BaseModel):
    landmarks: list[list[float]]


class FitRequest(BaseModel):
    optimizer: str = Field("de+lm", pattern="^(lm|de|de\\+lm)$")


class ViewRequest(BaseModel):
    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0
    light_azimuth: float | None = None  # None (both): lit as photographed, as make lights
    light_elevation: float | None = None
    expressions: dict[str, float] = {}
    shadows: bool | None = None  # None: as make casts them (under a given light)


class DatasetRequest(BaseModel):
    spec: dict


MAX_JSON = 1 * MB  # a JSON body (landmarks, a view, a dataset form)
MAX_SPEC_FILE = 1 * MB  # an uploaded spec file


def body_limit(method: str, path: str) -> int:
    """The largest request body a route takes, in bytes."""
    if method not in ("POST", "PUT", "PATCH"):
        return 0
    if method == "POST" and (path == "/api/photos" or path.endswith("/landmarks")):
        return MAX_UPLOAD + 64 * 1024  # the file and its multipart envelope
    if path.endswith("/datasets/spec"):
        return MAX_SPEC_FILE + 64 * 1024
    return MAX_JSON


def _parse_spec_file(text: str, filename: str) -> dict:
    import json

    from ..dataset.spec import parse_spec_text

    data = json.loads(text) if filename.endswith(".json") else parse_spec_text(text)
    if not isinstance(data, dict):
        raise FacesetError("the spec file must hold a mapping")
    return data


async def _read_limited(upload: UploadFile, limit: int = MAX_UPLOAD) -> bytes:
    data = await upload.read(limit + 1)
    if len(data) > limit:
        raise FacesetError(f"the upload is larger than {limit // MB} MB")
    return data


def create_app(data_dir: str | Path, model: MorphableModel, host: str = "127.0.0.1") -> FastAPI:
    """The app serving ``data_dir`` with ``model``, answering to the address ``host``."""
    store = DataStore(data_dir)
    service = Service(store, model)
    app = FastAPI(title="faceset", docs_url=None, redoc_url=None, openapi_url=None)
    app.state.service = service
    app.state.token = token = new_token()
    app.add_middleware(Guard, policy=HostPolicy(host), token=token, body_limit=body_limit)

    @app.exception_handler(HTTPException)
    async def routing(request: Request, exc: HTTPException):
        message = {404: "no such page or API route", 405: "method not allowed here"}
        return JSONResponse(
            {"error": message.get(exc.status_code, str(exc.detail))}, status_code=exc.status_code
        )

    @app.exception_handler(BusyError)
    async def busy(request: Request, exc: BusyError):
        return JSONResponse({"error": str(exc)}, status_code=429)

    @app.exception_handler(NotFoundError)
    async def not_found(request: Request, exc: NotFoundError):
        return JSONResponse({"error": str(exc)}, status_code=404)

    @app.exception_handler(FacesetError)
    async def user_error(request: Request, exc: FacesetError):
        return JSONResponse({"error": str(exc)}, status_code=400)

    @app.exception_handler(RequestValidationError)
    async def bad_request(request: Request, exc: RequestValidationError):
        first = exc.errors()[0] if exc.errors() else {}
        where = ".".join(str(p) for p in first.get("loc", ()) if p != "body")
        return JSONResponse(
            {"error": f"bad request: {where} {first.get('msg', '')}".strip()}, status_code=422
        )

    @app.exception_handler(Exception)
    async def internal(request: Request, exc: Exception):
        return JSONResponse({"error": f"internal error: {type(exc).__name__}"}, status_code=500)

    @app.get("/", response_class=HTMLResponse)
    def page():
        return (STATIC / "index.html").read_text()

    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/api/info")
    def info():
        return {
            "model": model.name,
            "expressions": service.preview_expressions(),
            "max_upload_mb": MAX_UPLOAD // MB,
            "token": token,
        }

    @app.post("/api/photos")
    async def upload_photo(file: Annotated[UploadFile, File()]):
        data = await _read_limited(file)
        return await run_in_threadpool(service.add_photo, data, file.filename or "photo")

    @app.get("/api/photos/{photo_id}")
    def photo(photo_id: str):
        return store.photo(photo_id)

    @app.get("/api/photos/{photo_id}/image")
    def photo_image(photo_id: str):
        return FileResponse(store.served(service.image_path(photo_id)), media_type="image/png")

    @app.post("/api/photos/{photo_id}/face/{index}")
    def choose_face(photo_id: str, index: int):
        return service.choose_face(photo_id, index)

    @app.put("/api/photos/{photo_id}/landmarks")
    def put_landmarks(photo_id: str, body: Landmarks):
        return service.set_landmarks(photo_id, body.landmarks)

    @app.post("/api/photos/{photo_id}/landmarks")
    async def upload_landmarks(photo_id: str, file: Annotated[UploadFile, File()]):
        data = await _read_limited(file)
        return await run_in_threadpool(
            service.upload_landmarks, photo_id, data, file.filename or "landmarks"
        )

    @app.get("/api/photos/{photo_id}/landmarks.{fmt}")
    def download_landmarks(photo_id: str, fmt: str):
        path = service.landmarks_file(photo_id, fmt)
        return FileResponse(path, filename=f"landmarks.{fmt}")

    @app.post("/api/photos/{photo_id}/fit")
    def fit(photo_id: str, body: FitRequest | None = None):
        return service.start_fit(photo_id, (body or FitRequest()).optimizer)

    @app.get("/api/photos/{photo_id}/fit/{name}")
    def fit_file(photo_id: str, name: str):
        return FileResponse(store.served(service.fit_file(photo_id, name)))

    @app.post("/api/photos/{photo_id}/preview")
    def preview(photo_id: str, body: ViewRequest):
        return Response(service.preview(photo_id, body.model_dump()), media_type="image/png")

    @app.post("/api/photos/{photo_id}/datasets")
    def dataset(photo_id: str, body: DatasetRequest):
        return service.start_dataset(photo_id, body.spec)

    @app.post("/api/photos/{photo_id}/datasets/spec")
    async def dataset_from_file(photo_id: str, file: Annotated[UploadFile, File()]):
        raw = await _read_limited(file, MAX_SPEC_FILE)
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise FacesetError("the spec file is not UTF-8 text") from None
        try:
            data = await run_in_threadpool(_parse_spec_file, text, file.filename or "")
        except ValueError:
            raise FacesetError("the spec file does not parse (YAML or JSON)") from None
        return await run_in_threadpool(service.start_dataset, photo_id, data)

    @app.get("/api/jobs")
    def jobs():
        return store.jobs()

    @app.get("/api/jobs/{job_id}")
    def job(job_id: str):
        return store.job(job_id)

    @app.post("/api/jobs/{job_id}/resume")
    def resume(job_id: str):
        return service.resume(job_id)

    @app.get("/api/jobs/{job_id}/images")
    def gallery(
        job_id: str,
        yaw: float | None = None,
        pitch: float | None = None,
        light_azimuth: float | None = None,
        light_elevation: float | None = None,
        expression: str | None = None,
    ):
        filters = {
            "yaw": yaw,
            "pitch": pitch,
            "light_azimuth": light_azimuth,
            "light_elevation": light_elevation,
            "expression": expression,
        }
        return service.gallery(job_id, filters)

    @app.get("/api/jobs/{job_id}/images/{index}.png")
    def gallery_image(job_id: str, index: int):
        return FileResponse(store.served(service.dataset_image(job_id, index)))

    @app.get("/api/jobs/{job_id}/dataset.zip")
    def download(job_id: str):
        return FileResponse(
            store.served(service.dataset_zip(job_id)),
            filename="dataset.zip",
            media_type="application/zip",
        )

    return app

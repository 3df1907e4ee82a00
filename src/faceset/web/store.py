"""Everything the server keeps, under one data directory, so that a restart loses nothing::

    photos/<id>/photo.png          the upload, decoded and re-encoded (EXIF rotation applied)
    photos/<id>/photo.json         faces found, the chosen face, the landmarks (as corrected)
    photos/<id>/fit/               the fit (faceset fit's outputs) and face_asset.npz
    jobs/<id>/job.json             kind, photo, status, progress, result or error
    jobs/<id>/dataset/             a dataset job's output (faceset make's layout)

Ids are made by the server (uuid4 hex) and checked against that form before any path is
built from them, so no request can name a path. What is served is a regular file inside the
data directory, resolved (:meth:`DataStore.served`): a symbolic link placed in the directory is
never followed. Photos that no fit and no job uses are removed once there are more than
``KEEP_UNUSED_PHOTOS`` of them (the oldest first).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import stat
import threading
import uuid
from pathlib import Path

from ..atomic import write_text
from ..errors import FacesetError

ID = re.compile(r"^[0-9a-f]{32}$")
KEEP_UNUSED_PHOTOS = 20


class NotFoundError(FacesetError):
    """A photo, job or file the server does not have."""


def new_id() -> str:
    return uuid.uuid4().hex


def check_id(value: str, what: str) -> str:
    if not ID.fullmatch(value or ""):
        raise NotFoundError(f"no such {what}")
    return value


class DataStore:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        (self.root / "photos").mkdir(parents=True, exist_ok=True)
        (self.root / "jobs").mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()

    def photo_dir(self, photo_id: str) -> Path:
        path = self.root / "photos" / check_id(photo_id, "photo")
        if not path.is_dir():
            raise NotFoundError("no such photo")
        return path

    def new_photo_dir(self) -> tuple[str, Path]:
        photo_id = new_id()
        path = self.root / "photos" / photo_id
        path.mkdir()
        return photo_id, path

    def job_dir(self, job_id: str) -> Path:
        path = self.root / "jobs" / check_id(job_id, "job")
        if not (path / "job.json").is_file():
            raise NotFoundError("no such job")
        return path

    def served(self, path: Path) -> Path:
        """``path`` if it is a regular file (not a link) inside the data directory, every
        folder on the way included; else :class:`NotFoundError`."""
        root = self.root.resolve()
        try:
            resolved = path.resolve(strict=True)
            mode = os.lstat(path).st_mode
        except (OSError, RuntimeError):
            raise NotFoundError("no such file") from None
        absolute = Path(os.path.abspath(path))
        if resolved != absolute or not resolved.is_relative_to(root) or not stat.S_ISREG(mode):
            raise NotFoundError("no such file")
        return resolved

    def regular_files(self, folder: Path):
        """The regular files under ``folder`` (sorted), links to files or folders skipped."""
        for top, dirs, files in os.walk(folder, followlinks=False):
            dirs[:] = sorted(d for d in dirs if not os.path.islink(os.path.join(top, d)))
            for name in sorted(files):
                path = Path(top) / name
                if stat.S_ISREG(os.lstat(path).st_mode):
                    yield path

    def prune_unused_photos(self, keep: int | None = None) -> list[str]:
        """Remove the oldest photos that have no fit and no job, beyond the newest ``keep``
        (default ``KEEP_UNUSED_PHOTOS``)."""
        keep = KEEP_UNUSED_PHOTOS if keep is None else keep
        used = {job.get("photo") for job in self.jobs()}
        unused = []
        for folder in (self.root / "photos").iterdir():
            if folder.name in used or not ID.fullmatch(folder.name) or (folder / "fit").exists():
                continue
            try:
                unused.append((folder.stat().st_mtime, folder))
            except OSError:
                continue
        unused.sort(reverse=True)
        removed = []
        for _, folder in unused[keep:]:
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder.name)
        return removed

    def read(self, path: Path) -> dict:
        return json.loads(path.read_text())

    def write(self, path: Path, data: dict) -> None:
        with self._lock:
            write_text(path, json.dumps(data, indent=1))

    def photo(self, photo_id: str) -> dict:
        return self.read(self.photo_dir(photo_id) / "photo.json")

    def save_photo(self, photo_id: str, data: dict) -> None:
        self.write(self.photo_dir(photo_id) / "photo.json", data)

    def job(self, job_id: str) -> dict:
        return self.read(self.job_dir(job_id) / "job.json")

    def save_job(self, data: dict) -> None:
        path = self.root / "jobs" / check_id(data["id"], "job")
        path.mkdir(exist_ok=True)
        self.write(path / "job.json", data)

    def jobs(self) -> list[dict]:
        out = []
        for path in sorted((self.root / "jobs").glob("*/job.json")):
            try:
                out.append(self.read(path))
            except (OSError, ValueError):
                continue
        return sorted(out, key=lambda j: j.get("created", 0))

    def mark_interrupted(self) -> None:
        """Jobs that were running when the server stopped (called at start-up)."""
        for job in self.jobs():
            if job["status"] in ("queued", "running"):
                job["status"] = "interrupted"
                job["error"] = (
                    "the server stopped while this job ran; resume it (datasets "
                    "continue where they stopped)"
                )
                self.save_job(job)

"""The identities of a ``faceset make`` input: one photo, or a folder with one identity per
photo (named after the file) and per subfolder (named after the folder, several photos of one
person)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import FacesetError
from .background import IMAGE_SUFFIXES

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


@dataclass(frozen=True)
class Identity:
    name: str
    photos: tuple[Path, ...]


def identity_name(text: str) -> str:
    """A name safe as a folder name and a label: letters, digits, '.', '_' and '-'."""
    name = _UNSAFE.sub("_", text).strip("._") or "identity"
    return name


def _photos(folder: Path) -> list[Path]:
    return sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".")
    )


def find_identities(path: str | Path, identity: str | None = None) -> list[Identity]:
    """The identities of ``path`` (a photo or a folder); ``identity`` names a single photo's."""
    path = Path(path)
    if path.is_file():
        return [Identity(identity_name(identity or path.stem), (path,))]
    if not path.is_dir():
        raise FacesetError(f"input {path} does not exist")
    if identity is not None:
        raise FacesetError("--identity names the person of a single photo, not of a folder")
    found = [Identity(identity_name(p.stem), (p,)) for p in _photos(path)]
    for sub in sorted(p for p in path.iterdir() if p.is_dir() and not p.name.startswith(".")):
        photos = _photos(sub)
        if photos:
            found.append(Identity(identity_name(sub.name), tuple(photos)))
    if not found:
        raise FacesetError(f"no photos in {path} (looked for {', '.join(IMAGE_SUFFIXES)})")
    names = [i.name for i in found]
    clash = sorted({n for n in names if names.count(n) > 1})
    if clash:
        raise FacesetError(f"two inputs would share the identity {clash[0]!r}; rename one")
    return found

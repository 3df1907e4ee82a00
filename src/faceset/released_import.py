"""Importing a package that keeps an exception at module level, without pinning the caller.

Some packages catch an error while they load and keep it in a module global (MediaPipe's audio
module keeps the ImportError of a missing ``sounddevice``). A kept exception holds its
traceback, the traceback its frames, and each frame, once its function returns, the frame of
its caller (``f_back``): every function on the stack that first imported the package stays
alive with the values its locals had when it returned (the texture step's photo-sized arrays,
for the whole process). :func:`import_released` imports a module and then drops the tracebacks
of the exceptions its package keeps (the exceptions themselves, and their messages, stay).
"""

from __future__ import annotations

import importlib
import sys
from types import ModuleType

__all__ = ["import_released"]


def import_released(name: str) -> ModuleType:
    """``importlib.import_module(name)``, with the tracebacks of the exceptions kept in the
    globals of its top-level package's modules set to None."""
    module = importlib.import_module(name)
    package = name.split(".")[0]
    for loaded in list(sys.modules.values()):
        if loaded is None or not getattr(loaded, "__name__", "").startswith(package + "."):
            continue
        for value in list(vars(loaded).values()):
            if isinstance(value, BaseException):
                value.__traceback__ = None
    return module

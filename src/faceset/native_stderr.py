"""Silencing what native libraries print on the process's standard error.

MediaPipe's and LiteRT's C++ sides write to file descriptor 2 directly while they load (absl
warnings, delegate INFO lines, a protobuf AttributeError they swallow themselves): Python's
``sys.stderr`` does not see it, so redirecting descriptor 2 is the only way to keep a
command's output to its own one-line messages.
"""

from __future__ import annotations

import contextlib
import os
import sys

__all__ = ["quiet_native_stderr"]


@contextlib.contextmanager
def quiet_native_stderr():
    """File descriptor 2 points at the null device within the block (Python exceptions still
    propagate; what Python itself writes to ``sys.stderr`` is flushed first)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)

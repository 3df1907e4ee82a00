"""Head rotations from yaw, pitch and roll with the signs of DESIGN.md.

Model space has +y up and +z toward the camera; image x grows to the right. The rotation is

    R = Rz(roll) @ Rx(-pitch) @ Ry(-yaw)

with the standard right-handed elementary rotations Rx, Ry, Rz: yaw is applied first (the
head turns on the neck), then pitch, then roll. With this sign choice a positive yaw moves the
nose tip (0, 0, 1) to -x (the image's left, the subject's right), a positive pitch moves it
up (+y), and a positive roll turns the head counter-clockwise as the viewer sees it.
"""

from __future__ import annotations

import numpy as np


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_matrix(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """The 3x3 head rotation for angles in degrees (see the module docstring)."""
    y, p, r = np.radians([yaw, pitch, roll])
    return _rz(r) @ _rx(-p) @ _ry(-y)


def angles_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) in degrees of a rotation built by :func:`rotation_matrix`.

    With a = -pitch and b = -yaw the last row of R is (-cos a sin b, sin a, cos a cos b) and
    R[0, 1] = -sin(roll) cos a, R[1, 1] = cos(roll) cos a, which gives the three angles for
    |pitch| < 90 degrees.
    """
    R = np.asarray(R, dtype=float)
    a = np.arcsin(np.clip(R[2, 1], -1.0, 1.0))
    b = np.arctan2(-R[2, 0], R[2, 2])
    roll = np.arctan2(-R[0, 1], R[1, 1])
    return float(np.degrees(-b)), float(np.degrees(-a)), float(np.degrees(roll))

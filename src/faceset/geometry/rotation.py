"""Head rotations from yaw, pitch and roll with the signs of DESIGN.md.

Model space has +y up and +z toward the camera; image x grows to the right. The rotation is

    R = Rz(roll) @ Rx(-pitch) @ Ry(-yaw)

with the standard right-handed elementary rotations Rx, Ry, Rz: yaw is applied first (the
head turns on the neck), then pitch, then roll. With this sign choice a positive yaw moves the
nose tip (0, 0, 1) to -x (the image's left, the subject's right), a positive pitch moves it
up (+y), and a positive roll turns the head counter-clockwise as the viewer sees it.
"""

from __future__ import annotations

import math

import numpy as np


def _rows(yaw, pitch, roll, cos, sin, radians) -> list[list]:
    """The nine entries of R = Rz(r) Rx(a) Ry(b), a = -pitch, b = -yaw, written out (one
    formula for floats and for arrays: ``cos``/``sin``/``radians`` from math or numpy)."""
    a, b, r = -radians(pitch), -radians(yaw), radians(roll)
    ca, sa, cb, sb, cr, sr = cos(a), sin(a), cos(b), sin(b), cos(r), sin(r)
    # Rx(a) Ry(b) rows: (cb, 0, sb), (sa sb, ca, -sa cb), (-ca sb, sa, ca cb)
    return [
        [cr * cb - sr * sa * sb, -sr * ca, cr * sb + sr * sa * cb],
        [sr * cb + cr * sa * sb, cr * ca, sr * sb - cr * sa * cb],
        [-ca * sb, sa, ca * cb],
    ]


def rotation_matrices(yaw, pitch, roll) -> np.ndarray:
    """Rotations (n, 3, 3) for arrays of angles in degrees (see the module docstring)."""
    angles = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(v, dtype=float)) for v in (yaw, pitch, roll))
    )
    return np.moveaxis(np.array(_rows(*angles, np.cos, np.sin, np.radians)), -1, 0)


def rotation_matrix(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """The 3x3 head rotation for angles in degrees (see the module docstring); plain floats,
    since the renderer and the landmark labels call it for every image."""
    return np.array(_rows(float(yaw), float(pitch), float(roll), math.cos, math.sin, math.radians))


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

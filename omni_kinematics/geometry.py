"""Wheel geometry and kinematics of the three-wheeled omni robot (chapter section 2, eq. 1-11).

Frames: the *field* frame is the world frame of ``S = [x, y, theta]``; the *body* frame is centred
at the robot's centre of mass O with wheel 1 on its x axis. All units SI, angles in radians.

Departure from the chapter: the printed eq. 3-4 cannot be the drive directions used later.
Eq. 3, ``D_i = R(theta) P_oi / L``, gives the radial (mounting) directions, and the values of eq. 4
match neither radial nor tangential vectors. Eq. 9 (the second term of eq. 8 is
``L theta_dot``), eq. 10 and eq. 16 all require ``D_i`` to be the tangent ``R(pi/2) P_oi / L`` in
the body frame, so that is what this module uses: at ``theta = 0`` ``D1 = (0, 1)``,
``D2 = (-sin 60, -cos 60)``, ``D3 = (sin 60, -cos 60)``. Eq. 7-8 also print ``phi`` and ``P_o``
where the rates ``phi_dot`` and ``P_o_dot`` are meant.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import TypeAlias

import numpy as np

from omni_runtime.config import check_fields, from_mapping

Vector3: TypeAlias = Sequence[float] | np.ndarray
"""Three per-wheel values: a sequence of floats or a shape (3,) array."""

_TAU = 2.0 * math.pi
_SPACING = (0.0, _TAU / 3.0, 2.0 * _TAU / 3.0)


def wrap_angle(a: float) -> float:
    """Return ``a`` normalised to [-pi, pi) (the project's only angle-normalisation helper).

    Raises ValueError for a non-finite angle, which has no direction to normalise.
    """
    if not math.isfinite(a):
        raise ValueError(f"wrap_angle: angle {a!r} is not finite; a finite angle in rad is needed")
    w = math.remainder(a, _TAU)  # exact, in [-pi, pi]; (a + pi) % tau - pi would round near +-pi
    return -math.pi if w >= math.pi else w


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters of one robot (SI units). Invalid values raise ValueError."""

    L: float = 0.20
    """Distance of each drive wheel from the centre of mass O, m (eq. 2); > 0."""
    r: float = 0.04
    """Drive-wheel radius, m (eq. 11); > 0."""
    m: float = 20.0
    """Robot mass, kg (eq. 12); > 0."""
    J: float = 0.6
    """Moment of inertia about the vertical axis through O, kg m^2 (eq. 12); > 0."""
    alpha: float = 2.5
    """Motor force per applied volt, N/V (eq. 13); > 0."""
    beta: float = 23.0
    """Motor force lost per m/s of wheel ground speed, N s/m (eq. 13-14); > 0."""
    u_max: float = 24.0
    """Largest motor voltage magnitude; commands are clipped to +-u_max, V; > 0."""
    odo_L: float = 0.17  # noqa: N815  (the API's name for the chapter's L of eq. 39)
    """Distance of each passive odometry wheel from O, m (eq. 39); > 0."""
    odo_r: float = 0.025
    """Passive odometry wheel radius, m (eq. 39); > 0."""
    odo_offset: float = math.pi / 3.0
    """Mounting angle of passive wheel i measured from drive wheel i, rad (section 5.4); finite."""

    def __post_init__(self) -> None:
        # each field stored as a float; all > 0 but the mounting angle
        check_fields(self, [f.name for f in fields(self) if f.name != "odo_offset"], lo_open=True)
        check_fields(self, ["odo_offset"], -math.inf, lo_open=True)

    @classmethod
    def from_mapping(cls, d: Mapping[str, float]) -> RobotParams:
        """Build from a mapping (e.g. a YAML section); missing keys keep their defaults."""
        return from_mapping(cls, d)


def wheel_angles(offset: float = 0.0) -> tuple[float, float, float]:
    """Mounting angles of wheels 1-3 in the body frame, 0, 2pi/3, 4pi/3 (+ offset), eq. 2."""
    return (_SPACING[0] + offset, _SPACING[1] + offset, _SPACING[2] + offset)


def drive_directions(theta: float, offset: float = 0.0) -> np.ndarray:
    """Field-frame unit drive directions ``R(theta) D_i`` of the three wheels, shape (3, 2).

    ``D_i = R(pi/2) P_oi / L``, the tangent at wheel i (positive for counter-clockwise rotation),
    as eq. 9, 10 and 16 require, not the radial vector of the printed eq. 3 (see module docstring).
    Row i is ``(-sin(theta + a_i), cos(theta + a_i))`` with ``a_i`` from :func:`wheel_angles`.
    """
    return np.array(drive_direction_rows(theta, offset))


def drive_direction_rows(theta: float, offset: float = 0.0
                         ) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """The rows of :func:`drive_directions` as plain floats, the same values (a controller's
    step needs three pairs of floats, not an array made and taken apart again)."""
    a1, a2, a3 = wheel_angles(offset)
    return ((-math.sin(theta + a1), math.cos(theta + a1)),
            (-math.sin(theta + a2), math.cos(theta + a2)),
            (-math.sin(theta + a3), math.cos(theta + a3)))


def wheel_matrix(theta: float, L: float, offset: float = 0.0) -> np.ndarray:
    """The matrix W of eq. 10-11 (3x3): row i is ``[-sin(theta + a_i), cos(theta + a_i), L]``.

    Row i maps the field-frame twist ``S_dot = [x_dot, y_dot, theta_dot]`` to the ground speed of
    wheel i along its drive direction; at offset 0 it equals eq. 10's printed matrix.
    """
    W = np.empty((3, 3))
    W[:, :2] = drive_directions(theta, offset)
    W[:, 2] = L
    return W


def wheel_matrix_inverse(theta: float, L: float, offset: float = 0.0) -> np.ndarray:
    """Closed-form ``W^-1 = diag(2/3, 2/3, 1/(3 L^2)) W^T`` (3x3).

    It holds because ``W^T W = diag(3/2, 3/2, 3 L^2)`` for three wheels spaced 2pi/3 apart
    (``sum R D_i (R D_i)^T = 3/2 I`` and ``sum R D_i = 0``), whatever the heading and offset.
    """
    Winv = wheel_matrix(theta, L, offset).T
    Winv[:2] *= 2.0 / 3.0
    Winv[2] *= 1.0 / (3.0 * L * L)
    return Winv


def wheel_speeds(
    vx: float,
    vy: float,
    omega: float,
    theta: float,
    L: float,
    r: float,
    offset: float = 0.0,
) -> np.ndarray:
    """Wheel angular speeds ``phi_dot = W S_dot / r`` (eq. 11), rad/s, shape (3,).

    ``vx, vy`` are field-frame velocities (m/s), ``omega`` the yaw rate (rad/s) and ``theta`` the
    field-frame heading (rad).
    """
    out = np.empty(3)
    rot = L * omega
    for i, a in enumerate(wheel_angles(offset)):
        out[i] = (-math.sin(theta + a) * vx + math.cos(theta + a) * vy + rot) / r
    return out


def body_velocity(
    phi_dot: Vector3,
    theta: float,
    L: float,
    r: float,
    offset: float = 0.0,
) -> tuple[float, float, float]:
    """Field-frame twist ``(vx, vy, omega)`` from wheel speeds: the inverse of eq. 11.

    Uses the closed form of :func:`wheel_matrix_inverse`: ``S_dot = r W^-1 phi_dot``.
    """
    if len(phi_dot) != 3:
        raise ValueError(f"body_velocity: phi_dot has {len(phi_dot)} entries; 3 are needed")
    vx = vy = s = 0.0
    for p, a in zip(phi_dot, wheel_angles(offset), strict=True):
        vx -= math.sin(theta + a) * p
        vy += math.cos(theta + a) * p
        s += p
    return (2.0 * r * vx / 3.0, 2.0 * r * vy / 3.0, r * s / (3.0 * L))

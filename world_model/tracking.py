"""Tracks of the team world model: one first-order Kalman filter per ball or opponent (7.1).

Pure, no ROS. A :class:`Track` holds a constant-velocity :class:`filterpy.kalman.KalmanFilter`
over ``[x, y, vx, vy]`` (field frame, m and m/s) driven by white acceleration noise, and a
confidence in [0, 1]. Each fusion step the sightings a track was given (from any number of robots)
are combined into one measurement in information form, ``R = (sum R_i^-1)^-1``,
``z = R sum R_i^-1 z_i``, which is exactly the sequence of the single updates for a linear
filter; so the sighting with the smaller covariance (the closer one) dominates.

The 2x2 symmetric matrices of the gates are tuples ``(xx, xy, yy)`` handled by the small helpers
here: a fusion step evaluates hundreds of them, and numpy's per-call cost is larger than the
arithmetic.

Rules of the chapter kept here:

* "An object in the field cannot move faster than an extreme value": :meth:`Track.reachable`,
  the speed gate of a sighting against the track's position at its last update.
* "a confidence factor" for every object, low-pass filtered: :meth:`Track.decay` (exponential in
  the time unseen) and :meth:`Track.hit` (each sighting moves the confidence towards 1 by
  ``gain * confidence of the sighting``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from filterpy.kalman import KalmanFilter

from omni_runtime.config import check_range

__all__ = [
    "Sym2",
    "Track",
    "TrackParams",
    "mahalanobis2",
    "sym_add",
    "sym_inverse",
    "sym_max_eigenvalue",
    "sym_min_eigenvalue",
    "sym_scale",
]

Sym2 = tuple[float, float, float]
"""A symmetric 2x2 matrix ``[[xx, xy], [xy, yy]]`` as ``(xx, xy, yy)``."""

_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


def sym_add(a: Sym2, b: Sym2) -> Sym2:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sym_scale(a: Sym2, k: float) -> Sym2:
    return (a[0] * k, a[1] * k, a[2] * k)


def sym_inverse(a: Sym2) -> Sym2:
    """Inverse of a positive-definite ``a``; ValueError when it is singular."""
    det = a[0] * a[2] - a[1] * a[1]
    if not det > 0.0:
        raise ValueError(f"covariance {a} is not positive definite")
    return (a[2] / det, -a[1] / det, a[0] / det)


def sym_max_eigenvalue(a: Sym2) -> float:
    half = 0.5 * (a[0] - a[2])
    return 0.5 * (a[0] + a[2]) + math.sqrt(half * half + a[1] * a[1])


def sym_min_eigenvalue(a: Sym2) -> float:
    half = 0.5 * (a[0] - a[2])
    return 0.5 * (a[0] + a[2]) - math.sqrt(half * half + a[1] * a[1])


def mahalanobis2(dx: float, dy: float, s: Sym2) -> float:
    """Squared Mahalanobis distance of ``(dx, dy)`` under covariance ``s`` (inf if singular)."""
    det = s[0] * s[2] - s[1] * s[1]
    if not det > 0.0:
        return math.inf
    return (s[2] * dx * dx - 2.0 * s[1] * dx * dy + s[0] * dy * dy) / det


@dataclass(frozen=True)
class TrackParams:
    """Motion and life of one kind of tracked object (ball or opponent). SI units."""

    max_speed: float
    """The extreme speed of 7.1: a sighting implying more is not this object, m/s; > 0."""
    accel_noise: float
    """White-acceleration spectral density of the constant-velocity model, m^2/s^3; > 0."""
    decay_time: float
    """Confidence falls by 1/e per this time unseen, s; > 0."""
    separation: float
    """Two such objects are never closer than this; nearer tracks are one object, m; >= 0."""
    initial_speed_sigma: float
    """Velocity standard deviation of a new track, m/s; > 0."""

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for name in ("max_speed", "accel_noise", "decay_time", "initial_speed_sigma"):
            object.__setattr__(self, name,
                               check_range(owner, name, getattr(self, name), lo_open=True))
        object.__setattr__(self, "separation", check_range(owner, "separation", self.separation))


def _process_noise(q: float, dt: float) -> np.ndarray:
    """Discrete white-acceleration noise of the constant-velocity model over ``dt``."""
    a, b, c = q * dt**3 / 3.0, q * dt**2 / 2.0, q * dt
    return np.array([[a, 0.0, b, 0.0], [0.0, a, 0.0, b], [b, 0.0, c, 0.0], [0.0, b, 0.0, c]])


@dataclass
class Track:
    """One ball or opponent hypothesis: Kalman filter, confidence, and this step's sightings."""

    id: int
    kf: KalmanFilter
    t: float
    """Time of the filter's state, s."""
    confidence: float
    last_seen: float
    """Stamp of the newest sighting given to the track, s."""
    update_t: float
    """Time of the last measurement update (or of the creation), s."""
    update_xy: tuple[float, float]
    update_var: float
    """Largest eigenvalue of the position covariance after the last update, m^2."""
    height: float = 0.0
    confirmed: bool = False
    # this step's sightings, in information form, and their confidences
    info: Sym2 = (0.0, 0.0, 0.0)
    info_z: tuple[float, float] = (0.0, 0.0)
    hits: list[float] = field(default_factory=list)

    @classmethod
    def start(cls, track_id: int, t: float, x: float, y: float, r: Sym2, height: float,
              params: TrackParams) -> Track:
        """A new track at the sighting ``(x, y)`` with covariance ``r``, at rest."""
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.array([[x], [y], [0.0], [0.0]])
        v = params.initial_speed_sigma**2
        kf.P = np.array([[r[0], r[1], 0.0, 0.0], [r[1], r[2], 0.0, 0.0],
                         [0.0, 0.0, v, 0.0], [0.0, 0.0, 0.0, v]])
        kf.H = _H
        return cls(id=track_id, kf=kf, t=t, confidence=0.0, last_seen=t, update_t=t,
                   update_xy=(x, y), update_var=sym_max_eigenvalue(r), height=height)

    # -- state ----------------------------------------------------------------------------
    @property
    def xy(self) -> tuple[float, float]:
        x = self.kf.x
        return (float(x[0, 0]), float(x[1, 0]))

    @property
    def velocity(self) -> tuple[float, float]:
        x = self.kf.x
        return (float(x[2, 0]), float(x[3, 0]))

    @property
    def position_covariance(self) -> Sym2:
        P = self.kf.P
        return (float(P[0, 0]), float(0.5 * (P[0, 1] + P[1, 0])), float(P[1, 1]))

    # -- time -----------------------------------------------------------------------------
    def predict(self, t: float, params: TrackParams) -> None:
        """Move the state to time ``t`` (no-op for ``t`` not after the state)."""
        dt = t - self.t
        if dt <= 0.0:
            return
        F = np.array([[1.0, 0.0, dt, 0.0], [0.0, 1.0, 0.0, dt],
                      [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
        self.kf.predict(F=F, Q=_process_noise(params.accel_noise, dt))
        self.t = t

    def decay(self, dt: float, params: TrackParams) -> None:
        """Confidence lost over ``dt`` seconds (applied every step; sightings restore it)."""
        if dt > 0.0:
            self.confidence *= math.exp(-dt / params.decay_time)

    # -- sightings ------------------------------------------------------------------------
    def reachable(self, x: float, y: float, stamp: float, r: Sym2, params: TrackParams,
                  sigmas: float) -> bool:
        """Could the object have got from its last update to ``(x, y)`` at ``max_speed``?

        The allowance is ``max_speed * |stamp - update_t|`` plus ``sigmas`` standard deviations
        of the sighting and of the track (largest axes), so noise alone never trips the gate.
        """
        dist = math.hypot(x - self.update_xy[0], y - self.update_xy[1])
        slack = sigmas * math.sqrt(sym_max_eigenvalue(r) + self.update_var)
        return dist <= params.max_speed * abs(stamp - self.update_t) + slack

    def innovation2(self, x: float, y: float, r: Sym2) -> float:
        """Squared Mahalanobis distance of a sighting from the predicted position."""
        px, py = self.xy
        return mahalanobis2(x - px, y - py, sym_add(self.position_covariance, r))

    def give(self, x: float, y: float, r: Sym2, confidence: float, stamp: float,
             height: float) -> None:
        """Add a sighting to this step's measurement (fused by :meth:`update`)."""
        w = sym_inverse(r)
        self.info = sym_add(self.info, w)
        self.info_z = (self.info_z[0] + w[0] * x + w[1] * y,
                       self.info_z[1] + w[1] * x + w[2] * y)
        self.hit(confidence, stamp, height)

    def hit(self, confidence: float, stamp: float, height: float) -> None:
        """Count a sighting for the confidence without a filter update (the creating one)."""
        self.hits.append(confidence)
        if stamp > self.last_seen:
            self.last_seen = stamp
        self.height = height

    def update(self, params: TrackParams, maneuver_chi2: float) -> bool:
        """Fuse this step's sightings into the filter; True when it judged a manoeuvre.

        A combined innovation beyond ``maneuver_chi2`` means the object changed its velocity
        (a kick, a turn) since the last update: the velocity is then opened up as if it could
        have changed by ``max_speed`` during that time, so the filter follows at once instead of
        lagging behind for the rest of the roll.
        """
        maneuver = False
        if self.info != (0.0, 0.0, 0.0):
            R = sym_inverse(self.info)
            zx = R[0] * self.info_z[0] + R[1] * self.info_z[1]
            zy = R[1] * self.info_z[0] + R[2] * self.info_z[1]
            if self.innovation2(zx, zy, R) > maneuver_chi2:
                dt = max(self.t - self.update_t, 1e-3)
                self.kf.P = self.kf.P + _process_noise(params.max_speed**2 / dt, dt)
                maneuver = True
            self.kf.update(np.array([zx, zy]), R=np.array([[R[0], R[1]], [R[1], R[2]]]))
            self.update_t = self.t
            self.update_xy = self.xy
            self.update_var = sym_max_eigenvalue(self.position_covariance)
        self.info, self.info_z = (0.0, 0.0, 0.0), (0.0, 0.0)
        return maneuver

    def settle_confidence(self, gain: float, confirm: float) -> None:
        """Raise the confidence by this step's hits (low-pass towards 1); confirm the track."""
        for c in self.hits:
            self.confidence += gain * c * (1.0 - self.confidence)
        self.hits.clear()
        if self.confidence >= confirm:
            self.confirmed = True

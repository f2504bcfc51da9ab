"""Signed envelopes for the team radio: HMAC-SHA256 tags, sequence numbers, a replay window.

Everything that crosses the radio between a team's ground station and its robots travels as an
``omni_msgs/SignedEnvelope``: the carried message serialized (CDR) plus its topic, type, the
sender, the key id and a 64-bit sequence number, all covered by an HMAC-SHA256 tag under the
team's 32-byte key (issue 9, item 4). The scheme follows MAVLink 2 message signing:

- the tag covers every field, so a flipped bit anywhere is caught (MAVLink: SHA-256 over key,
  header, payload, link id and timestamp, truncated to 48 bits; here the full 32-byte HMAC);
- the sequence number of a sender never goes back: ``max(last + 1, wall clock in µs)``, so a
  restarted sender goes on above its old numbers (MAVLink's 10 µs timestamp plays this part);
- the receiver keeps, per sender, the highest sequence accepted and the sequences accepted in
  the ``window`` below it (a span of the sender's clock, 0.5 s by default; IPsec's anti-replay
  window counts packets instead, but these sequences advance with the clock): a message is
  accepted once, a reordered one inside the window too, a repeated one ("replayed") or one below
  the window ("too old") never;
- a sender heard for the first time must carry a sequence no older than ``first_contact_max_age``
  by the receiver's wall clock (MAVLink: one minute), which bounds what a recorded message can do
  after a receiver restarts.

A per-team key authenticates the team, not the host: every holder of the key can sign as any
sender. This module never imports rclpy; :mod:`team_link.node` does the ROS side.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import random
import secrets
import stat
import struct
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "FORGED",
    "KEY_BYTES",
    "REPLAYED",
    "TAG_BYTES",
    "TOO_OLD",
    "TRUNCATED",
    "UNTAGGED",
    "WRONG_KEY",
    "Envelope",
    "Impairment",
    "KeyFileError",
    "ReplayWindow",
    "Route",
    "Signer",
    "Verifier",
    "default_key_path",
    "generate_key",
    "key_id",
    "load_key",
    "localhost_profile",
    "routes",
    "signed_bytes",
    "wall_clock_us",
    "write_key",
]

KEY_BYTES = 32
TAG_BYTES = 32
_DOMAIN = b"omni-soccer team_link v1\0"  # separates these tags from any other use of the key

# Reasons a received envelope is dropped (the counters on /diagnostics use these words).
UNTAGGED = "untagged"
TRUNCATED = "truncated tag"
WRONG_KEY = "wrong key"
FORGED = "forged"
REPLAYED = "replayed"
TOO_OLD = "too old"


def wall_clock_us() -> int:
    """The wall clock in microseconds since the epoch (the sequence floor)."""
    return time.time_ns() // 1000


def key_id(key: bytes) -> int:
    """The public name of a key: the first 8 bytes of its SHA-256, as an unsigned integer."""
    return int.from_bytes(hashlib.sha256(key).digest()[:8], "big")


def _field(data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + data


def signed_bytes(topic: str, type_name: str, sender: str, kid: int, sequence: int,
                 payload: bytes) -> bytes:
    """What the tag covers: every field, length-prefixed so no two field splits collide."""
    return b"".join((_DOMAIN, _field(topic.encode()), _field(type_name.encode()),
                     _field(sender.encode()), struct.pack(">QQ", kid, sequence),
                     _field(payload)))


@dataclass(frozen=True)
class Envelope:
    """The fields of ``omni_msgs/SignedEnvelope``."""

    topic: str
    type_name: str
    sender: str
    key_id: int
    sequence: int
    payload: bytes
    tag: bytes

    def body(self) -> bytes:
        return signed_bytes(self.topic, self.type_name, self.sender, self.key_id,
                            self.sequence, self.payload)


class Signer:
    """Seals messages of one sender under the team key."""

    def __init__(self, key: bytes, sender: str,
                 clock_us: Callable[[], int] = wall_clock_us) -> None:
        _check_key(key)
        self._key = key
        self.key_id = key_id(key)
        self.sender = sender
        self._clock = clock_us
        self.sequence = 0

    def seal(self, topic: str, type_name: str, payload: bytes) -> Envelope:
        self.sequence = max(self.sequence + 1, self._clock())
        body = signed_bytes(topic, type_name, self.sender, self.key_id, self.sequence, payload)
        tag = hmac.new(self._key, body, hashlib.sha256).digest()
        return Envelope(topic, type_name, self.sender, self.key_id, self.sequence, payload, tag)


class ReplayWindow:
    """Sequences accepted from one sender: the highest, and the set of those within ``span``
    below it (sequence units: µs of the sender's clock)."""

    def __init__(self, span: int) -> None:
        if span < 1:
            raise ValueError(f"replay window {span}; allowed: at least 1")
        self.span = span
        self.top: int | None = None
        self._seen: set[int] = set()

    def problem(self, sequence: int) -> str | None:
        """Why ``sequence`` must be refused (:data:`REPLAYED`, :data:`TOO_OLD`), else None."""
        if self.top is None or sequence > self.top:
            return None
        if self.top - sequence >= self.span:
            return TOO_OLD
        return REPLAYED if sequence in self._seen else None

    def accept(self, sequence: int) -> None:
        """Mark ``sequence`` seen (call only after :meth:`problem` said None)."""
        self._seen.add(sequence)
        if self.top is None or sequence > self.top:
            self.top = sequence
            floor = sequence - self.span
            self._seen = {s for s in self._seen if s > floor}


class Verifier:
    """Checks envelopes under the team key; counts every verdict by reason (``counts``)."""

    def __init__(self, key: bytes, window: float = 0.5, first_contact_max_age: float = 60.0,
                 clock_us: Callable[[], int] = wall_clock_us) -> None:
        _check_key(key)
        if not window > 0:
            raise ValueError(f"replay window {window} s; allowed: more than 0")
        self.window = max(1, round(window * 1e6))  # s -> sequence units (µs)
        self._key = key
        self.key_id = key_id(key)
        self.first_contact_max_age = first_contact_max_age
        self._clock = clock_us
        self._windows: dict[str, ReplayWindow] = {}
        self.counts: Counter[str] = Counter()
        self.accepted: Counter[str] = Counter()  # per sender

    def problem(self, env: Envelope) -> str | None:
        """Why ``env`` must be dropped, or None; does not change any state."""
        if not env.tag:
            return UNTAGGED
        if len(env.tag) != TAG_BYTES:
            return TRUNCATED
        if env.key_id != self.key_id:
            return WRONG_KEY
        good = hmac.new(self._key, env.body(), hashlib.sha256).digest()
        if not hmac.compare_digest(good, env.tag):
            return FORGED
        window = self._windows.get(env.sender)
        if window is None:
            oldest = self._clock() - int(self.first_contact_max_age * 1e6)
            return TOO_OLD if self.first_contact_max_age > 0 and env.sequence < oldest else None
        return window.problem(env.sequence)

    def verify(self, env: Envelope) -> str | None:
        """Accept ``env`` (None) or say why not; an accepted sequence is never accepted again."""
        reason = self.problem(env)
        if reason is not None:
            self.counts[reason] += 1
            return reason
        self._windows.setdefault(env.sender, ReplayWindow(self.window)).accept(env.sequence)
        self.counts["accepted"] += 1
        self.accepted[env.sender] += 1
        return None


# -- keys ------------------------------------------------------------------------------------
class KeyFileError(Exception):
    """A key file that must not be used, with what is wrong and how to fix it."""


def _check_key(key: bytes) -> None:
    if len(key) != KEY_BYTES:
        raise ValueError(f"a team key has {KEY_BYTES} bytes, not {len(key)}")


def default_key_path(team: str) -> Path:
    """``$XDG_CONFIG_HOME/omni-soccer/keys/<team>.key`` (``~/.config`` without XDG)."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "omni-soccer" / "keys" / f"{team}.key"


def generate_key() -> bytes:
    return secrets.token_bytes(KEY_BYTES)


def write_key(path: Path, key: bytes, *, force: bool = False) -> None:
    """Write ``key`` as hex to ``path``, mode 0600 from the first byte (folders 0700)."""
    _check_key(key)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    if force and path.exists():
        path.unlink()
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL
    try:
        fd = os.open(path, flags, 0o600)
    except FileExistsError:
        raise KeyFileError(f"{path} exists; give --force to replace it (every host of the "
                           "team then needs the new key)") from None
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")


def load_key(path: str | Path) -> bytes:
    """The key in ``path``; :class:`KeyFileError` if it is missing, readable by others or
    not 32 bytes (64 hex digits)."""
    p = Path(path)
    fix = "generate one with: omni-team-key generate --team <team>"
    try:
        st = p.stat()
    except OSError as err:
        raise KeyFileError(f"key file {p}: {err.strerror}; {fix}") from None
    if not stat.S_ISREG(st.st_mode):
        raise KeyFileError(f"key file {p} is not a regular file")
    if st.st_mode & 0o077:
        raise KeyFileError(f"key file {p} has mode {stat.S_IMODE(st.st_mode):04o}: group or "
                           f"others may read it; allowed: 0600 or 0400 (chmod 600 {p})")
    text = p.read_text(errors="replace").strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise KeyFileError(f"key file {p} does not hold hex digits; {fix}") from None
    if len(key) != KEY_BYTES:
        raise KeyFileError(f"key file {p} holds {len(key)} bytes; a team key has {KEY_BYTES} "
                           f"(64 hex digits); {fix}")
    return key


def localhost_profile() -> Path:
    """The Fast DDS profile (XML) that keeps a process on loopback: UDP bound to 127.0.0.1 only,
    no shared memory, discovery by unicast to localhost. For every process of a team host
    except the radio half of its team link, with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT``
    (any other range makes rmw_fastrtps add transports of its own)."""
    return Path(__file__).resolve().parent / "config" / "localhost_only.xml"


# -- what crosses the radio ------------------------------------------------------------------
@dataclass(frozen=True)
class Route:
    """One topic that crosses the radio: its name (same on both localhosts), type, QoS preset
    (a name in :mod:`omni_runtime.qos`) and whether the sender repeats its last message every
    ``repeat_period`` (state published on change, so a lost one or a link cut is made good)."""

    topic: str
    type_name: str
    qos: str
    repeat: bool = False


def _downlink(team: str) -> list[Route]:
    return [Route(f"/{team}/role_assignment", "omni_msgs/msg/RoleAssignment", "LATCHED", True),
            Route(f"/{team}/game_state", "omni_msgs/msg/GameState", "LATCHED", True),
            Route(f"/{team}/team_world_model", "omni_msgs/msg/TeamWorldModel", "STATE"),
            Route("/referee/state", "omni_msgs/msg/RefereeState", "LATCHED", True)]


def _uplink(team: str, robot: str) -> list[Route]:
    return [Route(f"/{team}/{robot}/local_world", "omni_msgs/msg/LocalWorld", "STATE"),
            Route(f"/{team}/{robot}/role_status", "omni_msgs/msg/RoleStatus", "STATE", True)]


def routes(side: str, team: str, robots: list[str]) -> tuple[list[Route], list[Route]]:
    """(outgoing, incoming) routes of a link: ``side`` ``robot`` (``robots`` is its one name)
    or ``ground`` (``robots``: the team's robots)."""
    up = [r for robot in robots for r in _uplink(team, robot)]
    if side == "robot":
        return up, _downlink(team)
    if side == "ground":
        return _downlink(team), up
    raise ValueError(f"side {side!r}; allowed: robot, ground")


@dataclass
class Impairment:
    """Test-only radio impairment applied by a sending link: drop an envelope with probability
    ``loss``, hold the others ``delay`` s (the kernel here has no netem; see README)."""

    loss: float = 0.0
    delay: float = 0.0
    seed: int = 1

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)

    @property
    def active(self) -> bool:
        return self.loss > 0.0 or self.delay > 0.0

    def delivers(self) -> bool:
        """False for an envelope the impaired radio loses."""
        return self.loss <= 0.0 or self._rng.random() >= self.loss

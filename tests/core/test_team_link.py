"""team_link core: signed envelopes, the replay window, key files and ``omni-team-key``."""

from __future__ import annotations

import dataclasses
import os
import stat
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from team_link.core import (
    FORGED,
    REPLAYED,
    TOO_OLD,
    TRUNCATED,
    UNTAGGED,
    WRONG_KEY,
    Envelope,
    Impairment,
    KeyFileError,
    ReplayWindow,
    Signer,
    Verifier,
    default_key_path,
    generate_key,
    key_id,
    load_key,
    routes,
    write_key,
)
from team_link.keys import main as team_key

KEY = bytes(range(32))
NOW_US = 1_800_000_000_000_000  # a fixed wall clock, µs


def clock() -> int:
    return NOW_US


def sealed(n: int = 1, window: float = 64e-6) -> tuple[list[Envelope], Verifier]:
    """``n`` envelopes one sequence (1 µs) apart, and a verifier with a window of 64 µs."""
    signer = Signer(KEY, "cyan/ground", clock)
    verifier = Verifier(KEY, window, 60.0, clock)
    return [signer.seal("/cyan/role_assignment", "omni_msgs/msg/RoleAssignment",
                        b"\x00\x01payload %d" % i) for i in range(n)], verifier


def test_round_trip_accepts_each_message_once() -> None:
    envs, verifier = sealed(3)
    assert [verifier.verify(e) for e in envs] == [None, None, None]
    assert verifier.counts["accepted"] == 3
    assert verifier.accepted["cyan/ground"] == 3
    assert len(envs[0].tag) == 32


def test_sequence_increases_and_stays_above_the_wall_clock() -> None:
    t = [NOW_US]
    signer = Signer(KEY, "cyan/r1", lambda: t[0])
    a = signer.seal("/t", "x/msg/Y", b"")
    b = signer.seal("/t", "x/msg/Y", b"")
    t[0] += 10_000_000  # 10 s later (or a restart): the clock takes over
    c = signer.seal("/t", "x/msg/Y", b"")
    assert (a.sequence, b.sequence, c.sequence) == (NOW_US, NOW_US + 1, NOW_US + 10_000_000)


FIELDS = ("topic", "type_name", "sender", "key_id", "sequence", "payload", "tag")


def _flip(env: Envelope, field: str, bit: int) -> Envelope:
    value = getattr(env, field)
    new: object
    if isinstance(value, int):
        new = value ^ (1 << (bit % 64))
        return dataclasses.replace(env, **{field: new})  # type: ignore[arg-type]
    if isinstance(value, str):  # names are ASCII: flip one of a character's 7 bits
        chars = list(value)
        i = (bit // 7) % len(chars)
        chars[i] = chr(ord(chars[i]) ^ 1 << (bit % 7))
        new = "".join(chars)
        return dataclasses.replace(env, **{field: new})  # type: ignore[arg-type]
    raw = bytearray(value)
    raw[(bit // 8) % len(raw)] ^= 1 << (bit % 8)
    new = bytes(raw)
    return dataclasses.replace(env, **{field: new})  # type: ignore[arg-type]


@given(field=st.sampled_from(FIELDS), bit=st.integers(0, 10_000))
def test_a_flipped_bit_anywhere_is_rejected(field: str, bit: int) -> None:
    envs, verifier = sealed()
    bad = _flip(envs[0], field, bit)
    expected = WRONG_KEY if field == "key_id" else FORGED
    assert verifier.verify(bad) == expected
    assert verifier.counts[expected] == 1 and verifier.counts["accepted"] == 0
    assert verifier.verify(envs[0]) is None  # the forgery did not spend the real sequence


def test_wrong_key_untagged_and_truncated_tags_are_rejected_by_reason() -> None:
    envs, verifier = sealed()
    other = Signer(bytes(32), "cyan/ground", clock).seal(envs[0].topic, envs[0].type_name,
                                                         envs[0].payload)
    same_id_other_key = dataclasses.replace(other, key_id=verifier.key_id)
    cases = [(other, WRONG_KEY), (same_id_other_key, FORGED),
             (dataclasses.replace(envs[0], tag=b""), UNTAGGED),
             (dataclasses.replace(envs[0], tag=envs[0].tag[:16]), TRUNCATED),
             (dataclasses.replace(envs[0], tag=envs[0].tag + b"\0"), TRUNCATED)]
    assert [verifier.verify(e) for e, _ in cases] == [r for _, r in cases]
    assert verifier.counts == {WRONG_KEY: 1, FORGED: 1, UNTAGGED: 1, TRUNCATED: 2}


def test_replayed_and_too_old_sequences_are_rejected() -> None:
    envs, verifier = sealed(70)
    for e in envs:
        assert verifier.verify(e) is None
    assert verifier.verify(envs[-1]) == REPLAYED
    assert verifier.verify(envs[10]) == REPLAYED  # inside the window of 64, already seen
    assert verifier.verify(envs[2]) == TOO_OLD    # 67 below the newest: outside the window
    assert verifier.counts == {"accepted": 70, REPLAYED: 2, TOO_OLD: 1}


def test_reordered_inside_the_window_is_accepted_once() -> None:
    envs, verifier = sealed(5)
    order = [envs[0], envs[3], envs[1], envs[4], envs[2]]
    assert [verifier.verify(e) for e in order] == [None] * 5
    assert [verifier.verify(e) for e in order] == [REPLAYED] * 5


def test_first_contact_must_be_recent_by_the_wall_clock() -> None:
    old = Signer(KEY, "cyan/r2", lambda: NOW_US - 61_000_000).seal("/t", "x/msg/Y", b"")
    recent = Signer(KEY, "cyan/r3", lambda: NOW_US - 59_000_000).seal("/t", "x/msg/Y", b"")
    verifier = Verifier(KEY, 0.5, 60.0, clock)
    assert verifier.verify(old) == TOO_OLD
    assert verifier.verify(recent) is None


def test_windows_are_per_sender() -> None:
    a = Signer(KEY, "cyan/r1", clock).seal("/t", "x/msg/Y", b"a")
    b = Signer(KEY, "cyan/r2", clock).seal("/t", "x/msg/Y", b"b")
    assert a.sequence == b.sequence
    verifier = Verifier(KEY, 0.5, 60.0, clock)
    assert verifier.verify(a) is None and verifier.verify(b) is None


@given(st.lists(st.integers(0, 200), max_size=300), st.integers(1, 70))
def test_replay_window_accepts_each_sequence_at_most_once(seqs: list[int], size: int) -> None:
    window = ReplayWindow(size)
    accepted: set[int] = set()
    for s in seqs:
        problem = window.problem(s)
        if problem is None:
            assert s not in accepted
            window.accept(s)
            accepted.add(s)
        else:
            assert (problem == REPLAYED and s in accepted) or problem == TOO_OLD
            assert window.top is not None and (s in accepted or window.top - s >= size)


def test_window_and_key_sizes_are_checked() -> None:
    with pytest.raises(ValueError, match="window"):
        ReplayWindow(0)
    with pytest.raises(ValueError, match="window"):
        Verifier(KEY, window=-1.0)
    with pytest.raises(ValueError, match="32 bytes"):
        Signer(b"short", "cyan/r1")


def test_routes_mirror_each_other() -> None:
    up_r1, down_r1 = routes("robot", "cyan", ["r1"])
    down_g, up_g = routes("ground", "cyan", ["r1", "r2"])
    assert down_r1 == down_g
    assert set(up_r1) < set(up_g)
    assert {r.topic for r in down_g} == {"/cyan/role_assignment", "/cyan/game_state",
                                         "/cyan/team_world_model", "/referee/state"}
    with pytest.raises(ValueError, match="side"):
        routes("venue", "cyan", [])


def test_impairment_loses_about_its_share() -> None:
    imp = Impairment(loss=0.3, seed=4)
    lost = sum(not imp.delivers() for _ in range(10_000))
    assert 2700 < lost < 3300
    assert all(Impairment().delivers() for _ in range(100))


# -- key files -------------------------------------------------------------------------------
def test_key_file_round_trip_mode_0600(tmp_path: Path) -> None:
    path = tmp_path / "keys" / "cyan.key"
    key = generate_key()
    write_key(path, key)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert load_key(path) == key
    with pytest.raises(KeyFileError, match="--force"):
        write_key(path, generate_key())
    write_key(path, generate_key(), force=True)
    assert load_key(path) != key


@pytest.mark.parametrize(("content", "mode", "match"), [
    (None, 0o600, "No such file"),
    ("ab" * 32, 0o644, "mode 0644"),
    ("ab" * 32, 0o640, "group or others"),
    ("ab" * 16, 0o600, "holds 16 bytes"),
    ("not hex at all", 0o600, "hex digits"),
])
def test_bad_key_files_are_refused(tmp_path: Path, content: str | None, mode: int,
                                   match: str) -> None:
    path = tmp_path / "team.key"
    if content is not None:
        path.write_text(content)
        os.chmod(path, mode)
    with pytest.raises(KeyFileError, match=match):
        load_key(path)


def test_omni_team_key_generate_and_show_id(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    assert team_key(["generate", "--team", "magenta"]) == 0
    path = default_key_path("magenta")
    assert path == tmp_path / "omni-soccer" / "keys" / "magenta.key"
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert team_key(["show-id", "--team", "magenta"]) == 0
    out = capsys.readouterr().out
    assert f"{key_id(load_key(path)):016x}" in out
    assert team_key(["generate", "--team", "magenta"]) == 2  # refuses to overwrite
    os.chmod(path, 0o644)
    assert team_key(["show-id", "--team", "magenta"]) == 2
    assert "chmod 600" in capsys.readouterr().err

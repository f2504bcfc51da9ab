"""omni-match's progress line (a terminal gets one updating line, a pipe plain lines) and its
--domain-id rule for parallel matches."""

from __future__ import annotations

import io

import pytest

from omni_bringup.match import Progress, _domains


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_on_a_terminal_rewrites_one_line_and_ends_it():
    out = Terminal()
    bar = Progress(60.0, out)
    bar.update(30.0, 100.0, (1, 0))
    bar.update(31.0, 101.0, (1, 0))  # within 0.2 s of the last: not drawn
    bar.update(60.0, 200.0, (2, 1), force=True)
    bar.close()
    text = out.getvalue()
    assert text.count("\r\033[K") == 2 and text.endswith("\n") and text.count("\n") == 1
    assert "[##########..........]   30.0/60 s | cyan 1 : 0 magenta" in text
    assert "0.30x real time" in text and "cyan 2 : 1 magenta" in text


def test_progress_into_a_pipe_prints_plain_lines_now_and_then():
    out = io.StringIO()
    bar = Progress(float("inf"), out, period=10.0)
    bar.update(1.0, 4.0, (0, 0))
    bar.update(2.0, 8.0, (0, 0))  # too soon for a pipe
    bar.close()
    assert out.getvalue() == "sim    1.0 s | cyan 0 : 0 magenta | wall     4 s | 0.25x real time\n"


def test_domain_ids_for_parallel_matches():
    assert _domains("80", 3) == [80, 81, 82]
    assert _domains("80,85", 2) == [80, 85]
    for bad, jobs in (("80,80", 2), ("x", 1), ("101", 2), ("-1", 1)):  # 101, 102: too high
        with pytest.raises(ValueError, match="--domain-id"):
            _domains(bad, jobs)
    with pytest.raises(ValueError, match="need 3 distinct"):
        _domains("80,81", 3)

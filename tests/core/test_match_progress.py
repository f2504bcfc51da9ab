"""omni-match's progress line (a terminal gets one updating line, a pipe plain lines), its
--domain-id rule for parallel matches, how --matches reads a finished match process and how
it prints the wins, draws and losses; the options it refuses."""

from __future__ import annotations

import io

import pytest

from omni_bringup.match import Progress, _domains, _outcome, _print_aggregate, main
from omni_bringup.match_stats import aggregate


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


def test_progress_gives_no_factor_in_the_first_wall_second():
    """The first line comes at the first tick: 0.01 s of sim in 0.02 ms of wall time is no
    real-time factor (it showed 510.75x)."""
    assert Progress(45.0).line(0.01, 2e-5, (0, 0)).endswith("wall     0 s | - real time")
    assert Progress(45.0).line(1.2, 1.0, (0, 0)).endswith("| 1.20x real time")


def test_domain_ids_for_parallel_matches():
    assert _domains("80", 3) == [80, 81, 82]
    assert _domains("80,85", 2) == [80, 85]
    for bad, jobs in (("80,80", 2), ("x", 1), ("101", 2), ("-1", 1)):  # 101, 102: too high
        with pytest.raises(ValueError, match="--domain-id"):
            _domains(bad, jobs)
    with pytest.raises(ValueError, match="need 3 distinct"):
        _domains("80,81", 3)


def test_the_outcome_of_a_match_process_of_matches_and_jobs():
    log = io.StringIO("pybullet build time ...\nmatch failed: sim refused its configuration\n")
    summary = '{"score": {"cyan": 2, "magenta": 1}, "sim_seconds": 60.0, "timed_out": false}'
    game, why = _outcome(0, summary, log)
    assert game is not None and game["score"] == {"cyan": 2, "magenta": 1} and why == ""
    game, why = _outcome(1, summary.replace("60.0", "12.5"), log)  # summary printed, exit 1
    assert game is None and why == "timed out at 12.5 s of sim time"
    game, why = _outcome(130, summary.replace("60.0", "7.0"), log)  # Ctrl-C: summary, exit 130
    assert game is None and why == "interrupted at 7.0 s of sim time"
    game, why = _outcome(2, "", log)
    assert game is None
    assert why == ("exit code 2: pybullet build time ... | match failed: sim refused its "
                   "configuration")


def test_the_plain_text_result_of_matches_names_wins_draws_losses_and_intervals():
    scores = [{"cyan": 2, "magenta": 1}, {"cyan": 0, "magenta": 0}, {"cyan": 0, "magenta": 3}]
    result = aggregate(scores) | {
        "games": [{"seed": s, **g} for s, g in zip((4, 5, 6), scores, strict=True)],
        "failed": ["seed 7: exit code 2: boom"], "cyan": "full", "opponent": "baseline"}
    out = io.StringIO()
    _print_aggregate(result, out)
    lines = out.getvalue().splitlines()
    assert lines[0] == "3 matches, cyan (full) vs magenta (baseline): 1 won, 1 drawn, 1 lost"
    assert lines[1].startswith("cyan win rate 0.33 (Wilson 95 %: 0.06 .. 0.79); mean goal "
                               "difference -0.67 (t 95 %: ")
    assert lines[2:5] == ["  seed 4: cyan 2 : 1 magenta", "  seed 5: cyan 0 : 0 magenta",
                          "  seed 6: cyan 0 : 3 magenta"]
    assert lines[5] == "1 failed: seed 7: exit code 2: boom"
    one = aggregate(scores[:1]) | {"games": [], "failed": [], "cyan": "full",
                                   "opponent": "full"}
    out = io.StringIO()
    _print_aggregate(one, out)
    assert "(t 95 %: needs 2 matches)" in out.getvalue()


@pytest.mark.parametrize(("args", "message"), [
    (["--duration", "0"], "--duration must be a positive number"),
    (["--duration", "inf"], "--duration must be a positive number"),
    (["--timeout", "nan"], "--timeout must be a positive number"),
    (["--timeout", "-3"], "--timeout must be a positive number"),
    (["--topics", "/sim/ground_truth, referee/state"], "absolute topic names"),
    (["--foxglove", "0"], "--foxglove must be a port"),
    (["--domain-id", "102"], "ids must be in 0..101"),
    (["--matches", "2", "--record", "x.mcap"], "name one match's files or port"),
])
def test_bad_options_are_refused_before_anything_starts(args, message, capsys):
    with pytest.raises(SystemExit) as stop:
        main(args)
    assert stop.value.code == 2
    assert message in capsys.readouterr().err

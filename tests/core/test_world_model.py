"""Team world-model construction (chapter 7.1) on hand-made sightings: no ROS."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence

import numpy as np
import pytest

from world_model.fusion import (
    ObjectKind,
    Possession,
    Report,
    ReportError,
    Sighting,
    TeamModel,
    TrackParams,
    WorldModelConstructor,
    WorldModelParams,
)

DT = 1.0 / 30.0  # vision period, s
OPP = ObjectKind.OPPONENT


def seen(x: float, y: float, kind: ObjectKind = OPP, sigma: float = 0.05,
         confidence: float = 0.9) -> Sighting:
    return Sighting(kind=kind, x=x, y=y, covariance=(sigma**2, 0.0, 0.0, sigma**2),
                    confidence=confidence)


def report(robot: str, t: float, x: float = 0.0, y: float = 0.0, *,
           ball: Sighting | None = None, obstacles: Sequence[Sighting] = (),
           has_ball: bool = False, team: str = "cyan", **kw: object) -> Report:
    cov = (0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.001)
    return Report(team=team, robot=robot, stamp=t, x=x, y=y, pose_covariance=cov,
                  pose_confidence=0.9, ball=ball, obstacles=tuple(obstacles), has_ball=has_ball,
                  **kw)  # type: ignore[arg-type]


def near(model: TeamModel, x: float, y: float, tol: float) -> list[int]:
    """Ids of the published opponents within ``tol`` of ``(x, y)``."""
    return [o.id for o in model.opponents if math.hypot(o.x - x, o.y - y) <= tol]


# -- duplicates -------------------------------------------------------------------------------
def test_one_opponent_seen_by_two_robots_is_one_track() -> None:
    rng = np.random.default_rng(1)
    wm = WorldModelConstructor("cyan")
    for k in range(30):
        t = k * DT
        # r1 is close (1 m) and precise; r2 far (4 m), noisier and biased by 0.15 m
        a = seen(3.0 + rng.normal(0, 0.03), 1.0 + rng.normal(0, 0.03), sigma=0.03)
        b = seen(3.15 + rng.normal(0, 0.1), 1.0 + rng.normal(0, 0.1), sigma=0.1)
        model = wm.step(t, [report("r1", t, 2.0, 1.0, obstacles=[a]),
                            report("r2", t, 3.0, 5.0, obstacles=[b])])
    assert len(model.opponents) == 1, model.opponents
    o = model.opponents[0]
    assert math.hypot(o.x - 3.0, o.y - 1.0) < 0.1
    assert o.confidence > 0.9


def test_two_opponents_close_together_stay_two() -> None:
    rng = np.random.default_rng(2)
    wm = WorldModelConstructor("cyan")
    truth = [(3.0, 0.0), (3.6, 0.0)]  # 0.6 m apart, centre to centre
    ids: set[tuple[int, ...]] = set()
    for k in range(60):
        t = k * DT
        reports = []
        for name, (rx, ry) in (("r1", (1.0, 0.0)), ("r2", (3.3, 3.0)), ("r3", (5.0, -1.0))):
            obs = [seen(x + rng.normal(0, 0.05), y + rng.normal(0, 0.05)) for x, y in truth]
            rng.shuffle(obs)  # a robot's list has no order
            reports.append(report(name, t, rx, ry, obstacles=obs))
        model = wm.step(t, reports)
        if k >= 10:
            ids.add(tuple(o.id for o in model.opponents))
    assert len(model.opponents) == 2
    for x, y in truth:
        assert len(near(model, x, y, 0.15)) == 1, (x, y, model.opponents)
    assert len(ids) == 1, f"track ids changed: {ids}"


# -- the rules of 7.1 --------------------------------------------------------------------------
def test_ball_sighting_implying_20_m_per_s_is_gated_out_and_counted() -> None:
    wm = WorldModelConstructor("cyan")
    for k in range(10):  # 10 Hz, ball at rest 1 m in front of r1
        model = wm.step(0.1 * k, [report("r1", 0.1 * k, ball=seen(1.0, 0.0, ObjectKind.BALL))])
    assert model.ball_known and model.ball is not None
    ball_id = model.ball.id
    assert wm.stats["speed gated"] == 0
    # 0.1 s later the ball is "seen" 2 m farther: 20 m/s > ball.max_speed 12 m/s
    model = wm.step(1.0, [report("r1", 1.0, ball=seen(3.0, 0.0, ObjectKind.BALL))])
    assert wm.stats["speed gated"] == 1
    assert model.ball is not None and model.ball.id == ball_id
    assert math.hypot(model.ball.x - 1.0, model.ball.y) < 0.05


def test_a_kicked_ball_within_the_speed_limit_is_followed() -> None:
    wm = WorldModelConstructor("cyan")
    for k in range(10):
        model = wm.step(0.1 * k, [report("r1", 0.1 * k, ball=seen(1.0, 0.0, ObjectKind.BALL))])
    ball_id = model.ball.id if model.ball else None
    for k in range(1, 4):  # kicked at 8 m/s along +y
        t = 0.9 + 0.1 * k
        model = wm.step(t, [report("r1", t, ball=seen(1.0, 0.8 * k, ObjectKind.BALL))])
    assert wm.stats["speed gated"] == 0
    assert model.ball is not None and model.ball.id == ball_id
    assert math.hypot(model.ball.x - 1.0, model.ball.y - 2.4) < 0.2
    assert 5.0 < model.ball.vy < 11.0


def test_opponent_sighting_faster_than_its_max_speed_is_gated_out_and_counted() -> None:
    params = WorldModelParams(sigma_base=0.01, sigma_per_metre=0.0)
    wm = WorldModelConstructor("cyan", params=params)
    for k in range(10):
        model = wm.step(k * DT, [report("r1", k * DT, obstacles=[seen(2.0, 0.0, sigma=0.01)])])
    assert len(model.opponents) == 1
    # 0.3 m in one frame is 9 m/s > opponent.max_speed 4 m/s, and within the 0.4 m separation
    model = wm.step(10 * DT, [report("r1", 10 * DT, obstacles=[seen(2.3, 0.0, sigma=0.01)])])
    assert wm.stats["speed gated"] == 1
    assert len(model.opponents) == 1 and abs(model.opponents[0].x - 2.0) < 0.02


def test_sighting_beyond_max_distance_is_ignored() -> None:
    wm = WorldModelConstructor("cyan", params=WorldModelParams(max_sighting_distance=6.0))
    for k in range(30):
        t = k * DT
        model = wm.step(t, [report("r1", t, 0.0, 0.0, ball=seen(6.5, 0.0, ObjectKind.BALL),
                                   obstacles=[seen(0.0, 7.0), seen(0.0, -5.0)])])
    assert not model.ball_known
    assert len(model.opponents) == 1 and near(model, 0.0, -5.0, 0.1)
    assert wm.stats["beyond max distance"] == 60


@pytest.mark.parametrize("close_robot", ["r1", "r2"])  # whichever is fused first
def test_the_closer_sighting_dominates_the_fused_position(close_robot: str) -> None:
    far_robot = "r2" if close_robot == "r1" else "r1"
    wm = WorldModelConstructor("cyan")
    for k in range(2):
        t = k * DT
        model = wm.step(t, [
            report(close_robot, t, 2.0, -0.8, obstacles=[seen(2.0, 0.0)]),  # 0.8 m away
            report(far_robot, t, 2.0, 6.0, obstacles=[seen(2.0, 0.5)]),  # 5.5 m away, 0.5 m off
        ])
    assert len(model.opponents) == 1
    o = model.opponents[0]
    # equal weights would give y = 0.25; sigma = 0.05 + 0.05 d weights the near one ~10:1
    assert 0.0 < o.y < 0.07, o


def test_a_teammate_seen_as_an_obstacle_is_not_an_opponent() -> None:
    wm = WorldModelConstructor("cyan")
    for k in range(30):
        t = k * DT
        r2 = (2.0 + 0.5 * t, 0.0)  # r2 drives along +x at 0.5 m/s
        model = wm.step(t, [
            report("r1", t, 0.0, 0.0, obstacles=[
                seen(r2[0] + 0.1, r2[1] + 0.05, ObjectKind.UNKNOWN),  # r2, colour unknown
                seen(3.0, -2.0),  # a real opponent
            ]),
            report("r2", t, *r2, vx=0.5, obstacles=[seen(3.0, -2.0)]),
            report("r3", t, 5.0, 3.0, obstacles=[
                seen(r2[0] - 0.3, r2[1] + 0.6, sigma=0.3),  # r2 seen from afar, far off
                seen(4.0, 4.0, ObjectKind.TEAMMATE),  # a teammate by its colour
                seen(3.0, -2.0),
            ]),
        ])
    assert len(model.opponents) == 1, model.opponents
    assert near(model, 3.0, -2.0, 0.1)
    assert wm.stats["teammates dropped"] == 90


def test_a_teammate_whose_reports_aged_out_is_no_longer_excluded() -> None:
    """The match uses active robots only: the rule above depends on r2's reports."""
    wm = WorldModelConstructor("cyan", params=WorldModelParams(age_out=0.5))
    wm.step(0.0, [report("r2", 0.0, 2.0, 0.0)])
    for k in range(1, 40):
        t = k * DT
        model = wm.step(t, [report("r1", t, obstacles=[seen(2.0, 0.0)])])
    assert near(model, 2.0, 0.0, 0.1)


# -- Kalman filter -----------------------------------------------------------------------------
def test_ball_filter_smooths_noise_and_tracks_a_rolling_ball() -> None:
    rng = np.random.default_rng(7)
    wm = WorldModelConstructor("cyan")
    v = (1.0, 0.5)
    raw_err, fused_err, v_err = [], [], []
    for k in range(120):  # 4 s at 30 Hz
        t = k * DT
        bx, by = -2.0 + v[0] * t, -1.0 + v[1] * t
        sx, sy = bx + rng.normal(0, 0.05), by + rng.normal(0, 0.05)
        model = wm.step(t, [report("r1", t, 0.0, 0.0, ball=seen(sx, sy, ObjectKind.BALL))])
        if t >= 1.0:  # after convergence
            assert model.ball_known and model.ball is not None
            raw_err.append(math.hypot(sx - bx, sy - by))
            fused_err.append(math.hypot(model.ball.x - bx, model.ball.y - by))
            v_err.append(math.hypot(model.ball.vx - v[0], model.ball.vy - v[1]))

    def rms(e: list[float]) -> float:
        return math.sqrt(sum(x * x for x in e) / len(e))

    assert rms(fused_err) < 0.7 * rms(raw_err), (rms(fused_err), rms(raw_err))
    assert rms(v_err) < 0.2, rms(v_err)
    assert wm.stats["manoeuvres"] <= 1


def test_time_varying_dt_from_stamps() -> None:
    """Irregular stamps: the filter predicts by each true interval, so the track stays on."""
    wm = WorldModelConstructor("cyan")
    t = 0.0
    rng = np.random.default_rng(3)
    for _ in range(60):
        t += float(rng.choice([DT, 2 * DT, 0.5 * DT]))
        model = wm.step(t, [report("r1", t, obstacles=[seen(1.0 + 2.0 * t, 0.5)])])  # 2 m/s
    assert len(model.opponents) == 1
    o = model.opponents[0]
    assert abs(o.x - (1.0 + 2.0 * t)) < 0.05 and abs(o.vx - 2.0) < 0.2


# -- confidence, tracks ------------------------------------------------------------------------
def test_track_confirmed_after_sightings_then_decays_and_is_deleted_unseen() -> None:
    wm = WorldModelConstructor("cyan")
    model = wm.step(0.0, [report("r1", 0.0, obstacles=[seen(2.0, 0.0)])])
    assert model.opponents == (), "one sighting is not yet an opponent"
    conf = []
    for k in range(1, 10):
        model = wm.step(k * DT, [report("r1", k * DT, obstacles=[seen(2.0, 0.0)])])
        conf.append(model.opponents[0].confidence if model.opponents else 0.0)
    assert conf[0] == 0.0 and conf[1] > 0.5, "confirmed by the third sighting"
    assert conf[-1] > 0.8
    assert all(b >= a for a, b in itertools.pairwise(conf))
    seen_last = model.opponents[0].last_seen
    unseen = []
    for k in range(10, 100):  # r1 reports, but sees nothing
        model = wm.step(k * DT, [report("r1", k * DT)])
        unseen.append(model.opponents[0].confidence if model.opponents else 0.0)
    assert all(b < a for a, b in itertools.pairwise(unseen) if b > 0.0)
    assert unseen[-1] == 0.0, "a track unseen for 3 s is deleted"
    assert seen_last == pytest.approx(9 * DT)


def test_a_single_false_ball_sighting_is_not_published() -> None:
    wm = WorldModelConstructor("cyan")
    for k in range(20):
        t = k * DT
        ball = seen(1.0, 1.0, ObjectKind.BALL) if k == 5 else None
        model = wm.step(t, [report("r1", t, ball=ball)])
        assert not model.ball_known


# -- robots ------------------------------------------------------------------------------------
def test_a_robot_that_stops_reporting_ages_out_and_comes_back() -> None:
    wm = WorldModelConstructor("cyan", params=WorldModelParams(age_out=1.0))
    names = ("r1", "r2", "r3", "r4")

    def tick(t: float, who: Sequence[str]) -> TeamModel:
        return wm.step(t, [report(n, t, float(i), 0.0, has_ball=n == "r4",
                                  ball=seen(3.0, 2.0, ObjectKind.BALL))
                           for i, n in enumerate(names) if n in who])

    for k in range(30):
        model = tick(k * DT, names)
    r4 = model.robots[3]
    assert r4.name == "r4" and r4.active and r4.has_ball and r4.x == 3.0
    last = r4.last_report
    for k in range(30, 75):  # r4 silent from t = 1.0 s
        model = tick(k * DT, names[:3])
        r4 = model.robots[3]
        age = k * DT - (last or 0.0)
        if age <= 1.0:
            assert r4.active and 0.0 < r4.confidence < 0.9
        else:
            assert not r4.active and not r4.has_ball and r4.confidence == 0.0
            assert r4.last_report == last, "aged out, its last report is kept"
            assert wm.awaited(k * DT) == frozenset(names[:3])
    assert not model.robots[3].active
    assert all(r.active for r in model.robots[:3]) and model.ball_known, "the others play on"
    model = tick(75 * DT, names)
    assert model.robots[3].active and model.robots[3].has_ball


def test_sightings_of_a_report_older_than_the_age_out_are_not_used() -> None:
    wm = WorldModelConstructor("cyan", params=WorldModelParams(age_out=0.5))
    wm.step(0.0, [report("r1", 0.0), report("r2", 0.0)])
    for k in range(1, 30):
        wm.step(k * DT, [report("r1", k * DT)])
    # r2's report for t = 0.1 arrives only now, at t = 1.0: too old to be used
    for k in range(30, 40):
        late = report("r2", 0.1 + (k - 30) * 0.001, obstacles=[seen(1.0, 1.0)])
        model = wm.step(k * DT, [late, report("r1", k * DT)])
    assert model.opponents == () and not model.robots[1].active


def test_awaited_at_the_start_is_the_whole_team() -> None:
    wm = WorldModelConstructor("cyan", params=WorldModelParams(age_out=1.0))
    assert wm.awaited(0.0) == frozenset()
    wm.add(report("r1", 0.0))
    assert wm.awaited(0.0) == frozenset({"r1", "r2", "r3", "r4"})
    assert wm.awaited(1.5) == frozenset()


# -- possession --------------------------------------------------------------------------------
def test_possession_with_hysteresis() -> None:
    params = WorldModelParams(possession_enter=0.45, possession_exit=0.6, sigma_base=0.01,
                              sigma_per_metre=0.0)
    wm = WorldModelConstructor("cyan", params=params)
    t = 0.0

    def hold(ball_x: float, *, opponent: tuple[float, float] | None = None,
             has_ball: bool = False, steps: int = 30) -> Possession:
        nonlocal t
        model = None
        for _ in range(steps):
            t += DT
            obs = [seen(*opponent, sigma=0.01)] if opponent else []
            model = wm.step(t, [report("r1", t, 0.0, 0.0, has_ball=has_ball, obstacles=obs,
                                       ball=seen(ball_x, 0.0, ObjectKind.BALL, sigma=0.01))])
        assert model is not None
        return model.possession

    assert hold(0.5) is Possession.NONE  # outside 0.45
    assert hold(0.4) is Possession.OWN  # inside 0.45
    assert hold(0.55) is Possession.OWN  # inside 0.6: kept
    assert hold(0.7) is Possession.NONE  # beyond 0.6: lost
    assert hold(0.7, has_ball=True) is Possession.OWN  # the ball sensor says so
    assert hold(1.5, opponent=(1.9, 0.0)) is Possession.OPPONENT
    assert hold(1.5, opponent=(1.9, 0.0), has_ball=True) is Possession.CONTESTED
    assert hold(1.5, opponent=(2.05, 0.0)) is Possession.OPPONENT  # 0.55 < 0.6: kept
    assert hold(1.5, opponent=(2.3, 0.0)) is Possession.NONE


# -- bad input ---------------------------------------------------------------------------------
def _garbage() -> list[Report]:
    good = report("r1", 0.5, ball=seen(1.0, 0.0, ObjectKind.BALL), obstacles=[seen(2.0, 0.0)])
    nan, inf = math.nan, math.inf
    return [
        dataclasses.replace(good, x=nan),
        dataclasses.replace(good, theta=inf),
        dataclasses.replace(good, pose_covariance=(nan,) * 9),
        dataclasses.replace(good, pose_confidence=1.5),
        dataclasses.replace(good, stamp=nan),
        dataclasses.replace(good, team="magenta"),
        dataclasses.replace(good, robot="r7"),
        dataclasses.replace(good, frame_id="cyan/r1/odom"),
        dataclasses.replace(good, stamp=0.1),  # older than r1's last (0.2)
        dataclasses.replace(good, stamp=0.2),  # as old as r1's last
        dataclasses.replace(good, ball=seen(nan, 0.0, ObjectKind.BALL)),
        dataclasses.replace(good, ball=seen(1.0, 0.0, OPP)),  # a ball that is no ball
        dataclasses.replace(good, obstacles=(seen(2.0, inf),)),
        dataclasses.replace(good, obstacles=(seen(2.0, 0.0, confidence=-0.1),)),
        dataclasses.replace(good, obstacles=(seen(2.0, 0.0, ObjectKind.BALL),)),
        dataclasses.replace(good, obstacles=(Sighting(OPP, 2.0, 0.0, (-1.0, 0, 0, 1.0)),)),
        # finite but huge (the fuzzer's 5e96: its square overflowed a float power)
        dataclasses.replace(good, ball=Sighting(ObjectKind.BALL, 1.0, 0.0,
                                                (5e96, 1e200, 1e200, 5e96))),
        dataclasses.replace(good, pose_covariance=(1e300,) * 9),
    ]


def test_bad_input_is_refused_and_leaves_the_model() -> None:
    def run(with_garbage: bool) -> tuple[TeamModel, WorldModelConstructor]:
        wm = WorldModelConstructor("cyan")
        for k in range(3):
            t = 0.1 * k
            wm.step(t, [report("r1", t, ball=seen(1.0, 0.0, ObjectKind.BALL),
                               obstacles=[seen(2.0, 0.0)])])
        if with_garbage:
            for bad in _garbage():
                with pytest.raises(ReportError) as err:
                    wm.add(bad)
                assert str(err.value)
        model = wm.step(0.3, [report("r1", 0.3, ball=seen(1.0, 0.0, ObjectKind.BALL),
                                     obstacles=[seen(2.0, 0.0)])])
        return model, wm

    clean, clean_wm = run(False)
    dirty, dirty_wm = run(True)
    assert dirty == clean, "refused reports changed the model"
    assert dirty_wm.stats == clean_wm.stats


def test_fusion_time_may_not_go_back() -> None:
    wm = WorldModelConstructor("cyan")
    wm.step(1.0, [])
    with pytest.raises(ValueError, match="not before the last"):
        wm.fuse(0.5)


def test_bad_parameters_are_refused_with_what_is_allowed() -> None:
    with pytest.raises(ValueError, match="delete_confidence"):
        WorldModelParams(delete_confidence=0.6, confirm_confidence=0.5)
    with pytest.raises(ValueError, match="possession_exit"):
        WorldModelParams(possession_enter=0.6, possession_exit=0.5)
    with pytest.raises(ValueError, match=r"max_sighting_distance = -1"):
        WorldModelParams(max_sighting_distance=-1.0)
    with pytest.raises(ValueError, match="max_speed"):
        TrackParams(max_speed=0.0, accel_noise=1.0, decay_time=1.0, separation=0.4,
                    initial_speed_sigma=1.0)
    with pytest.raises(ValueError, match="team"):
        WorldModelConstructor("blue")


def test_same_reports_give_the_same_models() -> None:
    rng = np.random.default_rng(11)
    script = []
    for k in range(40):
        t = k * DT
        script.append((t, [report(n, t, float(i), 0.0,
                                  ball=seen(2.0 + rng.normal(0, 0.1), 1.0, ObjectKind.BALL),
                                  obstacles=[seen(4.0 + rng.normal(0, 0.1), -1.0)])
                           for i, n in enumerate(("r1", "r2", "r3"))]))
    a, b = WorldModelConstructor("cyan"), WorldModelConstructor("cyan")
    assert [a.step(t, r) for t, r in script] == [b.step(t, r) for t, r in script]

"""The subtask supervisor's rules and a full episode on the fake kinematic robot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from motion_fakes import FakeRobot, HandOperator, LinePlanner

from posedyn_cli.config import load_pipeline, section
from posedyn_cli.control.admittance import AdmittanceParams
from posedyn_cli.control.episode import EpisodeControllers, run_episode
from posedyn_cli.control.force_admittance import AdmittanceCParams
from posedyn_cli.control.motion import ContactMotion, InteractionMotion, SpeedLimits
from posedyn_cli.control.supervisor import Supervisor, SupervisorParams
from posedyn_cli.errors import ConfigError
from posedyn_cli.interfaces.subtask import Subtask


def PLANNER() -> LinePlanner:
    """The demo line pressed with 20 N (4 mm into the 5000 N/m surface)."""
    return LinePlanner(force=20.0, depth=0.004)


S = Subtask  # the supervisor's states, short: they appear in most assertions
END = np.array([0.1, 0.0, 0.0])
Z = np.zeros(3)


def _sup(**kw) -> Supervisor:
    return Supervisor(SupervisorParams(**kw), END, max_duration=100.0, last_index=99.0)


def test_rules_in_order_with_events() -> None:
    s = _sup(release_dwell=0.0)  # the paper's rule: released at the first period below
    far = np.array([0.0, 0.0, 0.05])
    assert s.update(0.0, far, np.array([0, 0, 2.9]), Z, 0.0, False) == S.REACH
    assert s.update(0.1, far, np.array([0, 0, -3.0]), Z, 2.0, False) == S.EXECUTE  # |f_z| >= 3
    assert s.alpha == 1.0
    assert (
        s.update(0.2, far, np.array([0, 0, 10.0]), np.array([0, 8.0, 0]), 3.0, False) == S.EXECUTE
    )  # not over 8 N
    assert s.update(0.3, far, Z, np.array([0, -8.1, 0]), 4.0, False) == S.INTERACTION
    assert s.alpha == pytest.approx(0.18)
    # hysteresis: both |f_x| < 4 and |f_y| < 2 needed
    assert s.update(0.4, far, Z, np.array([4.1, 1.0, 0]), 4.0, False) == S.INTERACTION
    assert s.update(0.5, far, Z, np.array([3.9, 2.1, 0]), 4.0, False) == S.INTERACTION
    assert s.update(0.6, far, Z, np.array([3.9, 1.9, 0]), 4.0, False) == S.REACH
    assert s.update(0.7, END + [0, 0, 0.0029], Z, Z, 99.0, False) == S.DONE
    assert [(e.source, e.target) for e in s.events] == [
        (S.REACH, S.EXECUTE),
        (S.EXECUTE, S.INTERACTION),
        (S.INTERACTION, S.REACH),
        (S.REACH, S.DONE),
    ]
    assert [e.t for e in s.events] == [0.1, 0.3, 0.6, 0.7]
    assert "8.1" in s.events[1].reason


def _interacting(**kw) -> Supervisor:
    s = _sup(**kw)
    assert s.update(0.0, Z, Z, np.array([0, 9.0, 0]), 0.0, False) == S.INTERACTION
    return s


def test_done_in_contact_reads_the_distance_in_the_tangent_plane() -> None:
    """Pressed onto the surface, the tip's offset along the tool axis is not progress."""
    down = (0.0, 0.0, -1.0)  # z_E into the surface
    pressed = END + [0.002, 0.0, -0.004]  # 2 mm short along the surface, 4 mm deep
    s = _sup()
    assert s.end_distance(pressed, np.array([0, 0, 20.0]), down) == pytest.approx(0.002)
    assert s.end_distance(pressed, np.array([0, 0, 2.9]), down) == pytest.approx(
        np.hypot(0.002, 0.004)
    )
    assert s.end_distance(pressed, np.array([0, 0, 20.0])) == pytest.approx(np.hypot(0.002, 0.004))
    # in contact: done; the same place out of contact (or without the axis): not done
    assert s.update(0.0, pressed, np.array([0, 0, 20.0]), Z, 99.0, False, down) == S.DONE
    assert "(2.0 mm)" in s.events[-1].reason
    s = _sup()
    assert s.update(0.0, pressed, np.array([0, 0, 1.0]), Z, 99.0, False, down) == S.REACH
    assert s.update(0.1, pressed, np.array([0, 0, 20.0]), Z, 99.0, False) == S.EXECUTE
    assert s.update(0.2, pressed, np.array([0, 0, 20.0]), Z, 99.0, False) == S.EXECUTE
    # tilted tool: only the component along its own axis is left out
    tilt = (0.0, np.sin(0.3), -np.cos(0.3))
    gap = pressed - END
    along = gap @ np.asarray(tilt)
    want = np.linalg.norm(gap - along * np.asarray(tilt))
    assert _sup().end_distance(pressed, np.array([0, 0, 20.0]), tilt) == pytest.approx(want)


def test_release_dwell_ignores_a_brief_dip_and_releases_a_sustained_one() -> None:
    s = _interacting(release_dwell=0.4)
    low, high = np.array([1.0, 0.5, 0]), np.array([1.0, 2.5, 0])
    t = 0.02
    for _ in range(15):  # 0.02 .. 0.30 s below the thresholds: a dip, not a release
        assert s.update(t, Z, Z, low, 1.0, False) == S.INTERACTION
        t += 0.02
    assert s.update(t, Z, Z, high, 1.0, False) == S.INTERACTION  # |f_y| 2.5 N: dwell restarts
    t += 0.02
    start = t
    while s.update(t, Z, Z, low, 1.0, False) == S.INTERACTION:
        t += 0.02
        assert t < 2.0
    assert s.subtask == S.REACH
    assert t - start == pytest.approx(0.4, abs=1e-9)  # released exactly one dwell later
    assert [(e.source, e.target) for e in s.events] == [
        (S.REACH, S.INTERACTION),
        (S.INTERACTION, S.REACH),
    ]
    assert s.events[-1].t == pytest.approx(start + 0.4)
    assert "for 0.40 s" in s.events[-1].reason


def test_release_pending_only_while_the_dwell_runs() -> None:
    s = _interacting(release_dwell=0.4)
    assert not s.release_pending  # the hand force is above the thresholds
    s.update(0.02, Z, Z, np.array([1.0, 0.5, 0]), 1.0, False)
    assert s.release_pending  # below them: the arm stops coasting on admittance A
    s.update(0.04, Z, Z, np.array([1.0, 2.5, 0]), 1.0, False)
    assert not s.release_pending  # the hand pushes again
    t = 0.06
    while s.update(t, Z, Z, np.array([1.0, 0.5, 0]), 1.0, False) == S.INTERACTION:
        t += 0.02
    assert not s.release_pending  # released: no longer interacting


def test_release_dwell_restarts_with_each_interaction() -> None:
    s = _interacting(release_dwell=0.1)
    low = np.array([0.5, 0.5, 0])
    assert s.update(0.05, Z, Z, low, 1.0, False) == S.INTERACTION
    assert s.update(0.16, Z, Z, low, 1.0, False) == S.REACH  # 0.11 s below
    # a dip left over from the first interaction must not shorten the second one's dwell
    assert s.update(0.20, Z, Z, np.array([0, -8.5, 0]), 1.0, False) == S.INTERACTION
    assert s.update(0.22, Z, Z, low, 1.0, False) == S.INTERACTION
    assert s.update(0.30, Z, Z, low, 1.0, False) == S.INTERACTION
    assert s.update(0.32, Z, Z, low, 1.0, False) == S.REACH
    # the x threshold alone also keeps the interaction (and restarts the dwell)
    s = _interacting(release_dwell=0.1)
    for k, fx in enumerate([1.0, 4.5, 1.0, 1.0, 1.0, 1.0, 1.0]):
        sub = s.update(0.04 * (k + 1), Z, Z, np.array([fx, 0.5, 0]), 1.0, False)
    assert sub == S.REACH and s.events[-1].t == pytest.approx(0.24)  # 0.12 s + 0.1 s dwell


def test_landing_on_the_mold_cuts_the_dwell_short_but_the_grab_in_contact_does_not() -> None:
    s = _sup(release_dwell=0.4)
    pressed, low = np.array([0, 0, 10.0]), np.array([0.5, 0.5, 0])
    assert s.update(0.0, Z, pressed, np.array([0, 9.0, 0]), 1.0, False) == S.INTERACTION
    # still on the mold just after the grab, the hand force dipping: no release
    assert s.update(0.02, Z, pressed, low, 1.0, False) == S.INTERACTION
    assert s.update(0.04, Z, np.array([0, 0, 2.0]), low, 1.0, False) == S.INTERACTION  # lifted
    assert s.update(0.06, Z, Z, low, 1.0, False) == S.INTERACTION
    # the tool lands again with the hand force low: released before the dwell is over
    assert s.update(0.08, Z, np.array([0, 0, -3.5]), low, 1.0, False) == S.REACH
    assert "dwell cut short" in s.events[-1].reason and s.events[-1].t == 0.08
    # ... and a landing while the hand still pushes (over the thresholds) is not a release
    s = _sup(release_dwell=0.4)
    assert s.update(0.0, Z, Z, np.array([0, 9.0, 0]), 1.0, False) == S.INTERACTION
    assert s.update(0.02, Z, pressed, np.array([0, 3.0, 0]), 1.0, False) == S.INTERACTION
    # the next interaction's reason says how soon after the release it came
    s = _sup(release_dwell=0.0)
    s.update(0.0, Z, Z, np.array([0, 9.0, 0]), 1.0, False)
    s.update(0.1, Z, Z, low, 1.0, False)
    assert s.update(0.35, Z, Z, np.array([0, 9.0, 0]), 1.0, False) == S.INTERACTION
    assert "0.25 s after the last release" in s.events[-1].reason


def test_release_dwell_in_the_pipeline_table(tmp_path) -> None:
    shipped = load_pipeline(Path(__file__).parents[1] / "pipelines" / "layup.toml")
    params = section(shipped, "supervisor", SupervisorParams)
    assert 0.3 <= params.release_dwell <= 0.5  # shipped: filtered, paper thresholds kept
    assert (params.enter_force_y, params.release_force_x, params.release_force_y) == (8, 4, 2)
    bad = tmp_path / "bad.toml"
    bad.write_text("[supervisor]\nrelease_dwell = -0.1\n")
    with pytest.raises(
        ConfigError, match=r"supervisor\.release_dwell is -0\.1, expected a number in \[0, 10\] s"
    ):
        section(load_pipeline(bad), "supervisor", SupervisorParams)
    bad.write_text('[supervisor]\nrelease_dwell = "long"\n')
    with pytest.raises(ConfigError, match="supervisor.release_dwell must be a number"):
        section(load_pipeline(bad), "supervisor", SupervisorParams)


def test_optional_x_threshold_and_inner_validation() -> None:
    s = _sup(enter_force_x=6.0)
    assert s.update(0.0, Z, Z, np.array([6.5, 0, 0]), 0.0, False) == S.INTERACTION
    with pytest.raises(ValueError, match="interaction_frame"):
        SupervisorParams(interaction_frame="J")
    with pytest.raises(ValueError, match="hysteresis"):
        SupervisorParams(release_force_y=9.0)


def test_safety_stops() -> None:
    s = _sup()
    s.update(0.0, Z, np.array([0, 0, 51.0]), Z, 0.0, False)
    assert s.subtask == S.ABORTED and "50 N" in s.abort_reason
    s = _sup(stall_time=1.0)
    for k in range(30):
        s.update(0.1 * k, Z, Z, Z, 10.0, False)
    assert s.subtask == S.ABORTED and "no progress" in s.abort_reason
    s = _sup(stall_time=1.0)  # stuck at the last sample: incomplete, not aborted
    for k in range(30):
        s.update(0.1 * k, Z, Z, Z, 99.0, False)
    assert s.subtask == S.INCOMPLETE and s.abort_reason is None
    s = Supervisor(SupervisorParams(), END, max_duration=1.0)
    for k in range(30):
        s.update(0.1 * k, Z, Z, Z, float(k), False)
    # the time limit is not a safety stop: the run ends incomplete, its reason in the event
    assert s.subtask == S.INCOMPLETE and s.abort_reason is None
    assert "time limit" in s.events[-1].reason and "within 1.0 s" in s.events[-1].reason


def _controllers(start: S, max_duration: float = 30.0, **sup: float) -> EpisodeControllers:
    planner = LinePlanner(force=20.0, depth=0.004)
    a = AdmittanceParams(mass=(0.8, 0.8, 0.8, 0.1, 0.1, 0.1), damping=(0.4,) * 6)
    sup = Supervisor(SupervisorParams(**sup), planner.end, max_duration, planner.n - 1.0, start)
    return EpisodeControllers(
        ContactMotion.from_params(AdmittanceCParams(), SpeedLimits()),
        InteractionMotion.from_params(a, SpeedLimits(0.2, 1.0)),
        sup,
    )


def test_episode_nominal_tracks_force_and_completes() -> None:
    robot = FakeRobot([0.0, 0.0, -0.0015])
    log = run_episode(robot, PLANNER(), _controllers(S.EXECUTE))
    a = log.arrays()
    assert log.final_subtask == S.DONE and not log.aborted
    late = a["t"] > 1.0
    assert np.sqrt(np.mean((a["normal_force"][late] - 20.0) ** 2)) < 0.3
    assert abs(a["t"][-1] - 3.0) < 0.5  # 6 cm at 2 cm/s


def test_episode_free_start_reaches_contact_softly() -> None:
    robot = FakeRobot([0.0, 0.0, 0.01])
    log = run_episode(robot, PLANNER(), _controllers(S.REACH))
    a = log.arrays()
    kinds = [(e.source, e.target) for e in log.events]
    assert kinds[0] == (S.REACH, S.EXECUTE) and log.final_subtask == S.DONE
    assert a["normal_force"].max() < 2 * 20.0  # no impact over twice the desired force


def _pull_hold_release(**sup: float):
    hand = HandOperator(t_grab=1.0, t_move=0.5, t_release=3.0, offset=[0.0, 0.03, 0.03])
    robot = FakeRobot([0.0, 0.0, -0.0015], operator=hand)
    return run_episode(robot, PLANNER(), _controllers(S.EXECUTE, **sup), hook=None)


def test_episode_interaction_pull_hold_release_then_resume() -> None:
    # the default dwell: one grab is one interaction. The hand (an undamped spring against
    # the nearly free admittance A) moves the tool until 1.5 s, holds still, lets go at 3 s.
    # Once its force stays under the release thresholds the arm no longer coasts on
    # admittance A, so a still hold and a let-go look alike: the dwell ends the interaction
    # during the hold or right after the let-go, never before the hand stopped moving
    log = _pull_hold_release()
    assert [(e.source, e.target) for e in log.events] == [
        (S.EXECUTE, S.INTERACTION),
        (S.INTERACTION, S.REACH),
        (S.REACH, S.EXECUTE),
        (S.EXECUTE, S.DONE),
    ]
    release = log.events[1]
    assert 1.5 + 0.4 <= release.t < 3.5 and "released" in release.reason
    a = log.arrays()
    inter = a["subtask"] == S.INTERACTION
    assert a["position"][inter, 2].max() > 0.005  # pulled off the surface
    assert np.abs(a["normal_force"]).max() < 2 * 20.0  # no hard landing after the let-go
    # the paper's rule without a dwell releases at the hand force's first dip under 2 N and
    # re-enters when the reach motion pushes the tool back into the hand: the chatter
    chatter = _pull_hold_release(release_dwell=0.0)
    assert sum(e.target == S.INTERACTION for e in chatter.events) >= 3
    assert chatter.final_subtask == S.DONE


def test_episode_robot_error_aborts_with_message() -> None:
    robot = FakeRobot([0.0, 0.0, -0.0015], max_speed=0.001)
    log = run_episode(robot, PLANNER(), _controllers(S.EXECUTE))
    assert log.aborted and "speed" in log.abort_reason
    assert log.events[-1].target == S.ABORTED


def test_reach_force_floor_applies_outside_execution_only() -> None:
    s = _sup(reach_force_floor=4.5)
    assert s.desired_force_for(S.REACH, 10.0) == pytest.approx(4.5)  # 0.18 * 10 = 1.8 N
    assert s.desired_force_for(S.REACH, 40.0) == pytest.approx(0.18 * 40.0)
    assert s.desired_force_for(S.EXECUTE, 2.0) == pytest.approx(2.0)  # no floor in contact
    assert _sup(reach_force_floor=0.0).desired_force_for(S.REACH, 10.0) == pytest.approx(1.8)
    with pytest.raises(ValueError, match="reach_force_floor"):
        _sup(reach_force_floor=-1.0)

"""Paper mode: the switches of pipelines/layup.toml, pipelines/paper.toml, the fair DMP, the
offline reference playback, the paper's metric windows and compare --side-by-side."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import math
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from run_dir_fakes import make_run_dir, run_frame, straight_demo
from test_dmp import synthetic_demo

from posedyn_cli import planners
from posedyn_cli.cli import cli
from posedyn_cli.config import load_pipeline
from posedyn_cli.control.force_admittance import AdmittanceC, AdmittanceCParams
from posedyn_cli.control.motion import ContactMotion, SpeedLimits
from posedyn_cli.geometry.quaternion import (
    angular_distance,
    quat_from_rotvec,
    quat_mul,
    rotation_matrix,
)
from posedyn_cli.io.run_dir import Subtask, events_frame
from posedyn_cli.io.trajectory import Trajectory
from posedyn_cli.learning.dmp_fit import fit_dmp, forcing_tail_ratio
from posedyn_cli.learning.dmp_planner import DmpPlanner
from posedyn_cli.learning.playback import OfflinePlanner
from posedyn_cli.learning.settings import DSFitTable
from posedyn_cli.metrics import compute_run_metrics
from posedyn_cli.task.config import (
    InteractionParams,
    InteractionSpec,
    ScenarioConfig,
    load_reproduce_settings,
)
from posedyn_cli.task.scenario import start_pose

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))
import pipeline_toml  # noqa: E402
import switch_table  # noqa: E402


@pytest.fixture(scope="module")
def demo() -> Trajectory:
    return synthetic_demo()


# ---------------------------------------------------------------- the DMP baseline
def test_auto_ridge_keeps_the_forcing_term_past_tau_within_the_demo_range(demo) -> None:
    fit = fit_dmp(demo, n_weights=50)
    assert fit.stats["regularization_auto"] is True
    ratio = forcing_tail_ratio(fit.build(), fit.execution_time)
    assert ratio <= 1.0
    assert fit.stats["forcing_tail_ratio"] == pytest.approx(ratio)
    # it is the smallest of the grid that does: the one before it (if any) does not
    lam = fit.stats["regularization"]
    grid = [0.0, *(10.0**k for k in range(-10, 3))]
    k = grid.index(lam)
    if k > 0:
        before = fit_dmp(demo, n_weights=50, regularization=grid[k - 1])
        assert forcing_tail_ratio(before.build(), before.execution_time) > 1.0
    fixed = fit_dmp(demo, n_weights=50, regularization=0.0)
    assert fixed.stats["regularization"] == 0.0 and fixed.stats["regularization_auto"] is False


def test_dmp_speed_caps_scale_the_step_and_keep_its_direction(demo) -> None:
    fit = fit_dmp(demo, n_weights=20)
    free, capped = DmpPlanner(fit), DmpPlanner(fit, max_linear_speed=0.01, max_angular_speed=0.02)
    p, q = demo.positions[0] + [0.0, 0.0, 0.05], demo.quaternions[0]
    for pl in (free, capped):
        pl.reset(demo.positions[0], q)
    for _ in range(30):
        a, b = free.step(p, q, 0.02), capped.step(p, q, 0.02)
    va, vb = np.asarray(a.linear_velocity), np.asarray(b.linear_velocity)
    assert np.linalg.norm(va) > 0.01
    assert np.linalg.norm(vb) == pytest.approx(0.01)
    np.testing.assert_allclose(vb / np.linalg.norm(vb), va / np.linalg.norm(va), atol=1e-9)
    np.testing.assert_allclose(b.position, p + 0.02 * vb, atol=1e-12)
    assert np.linalg.norm(b.angular_velocity) <= 0.02 + 1e-9
    with pytest.raises(ValueError, match="speed caps"):
        DmpPlanner(fit, max_linear_speed=0.0)


def test_movement_primitives_private_step_is_pinned() -> None:
    # learning/dmp_step.py imports movement_primitives' private RK4 step and corrects its
    # forcing-term times for 0.9.x: pyproject pins the version below 0.10
    spec = next(
        r
        for r in tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
        if r.startswith("movement-primitives")
    )
    assert "<0.10" in spec
    version = importlib.metadata.version("movement-primitives")
    assert tuple(int(x) for x in version.split(".")[:2]) == (0, 9)
    from movement_primitives.dmp._dmp import DEFAULT_DMP_STEP_FUNCTION, DMP_STEP_FUNCTIONS

    assert DEFAULT_DMP_STEP_FUNCTION in DMP_STEP_FUNCTIONS


# ---------------------------------------------------------------- controller switches
def test_explicit_correction_step_is_explicit_euler_and_rings_at_the_paper_gains() -> None:
    p = AdmittanceCParams(discretisation="explicit-correction")  # m 1, b 80, k 10
    c = AdmittanceC(p, capped=False)
    c.rate, c.error = 0.01, 0.0
    r1 = c.update(0.0, 0.02)
    assert r1 == pytest.approx(0.01 * (1 - 0.02 * 80.0))  # factor -0.6: flips sign
    e1 = c.error
    assert e1 == pytest.approx(0.02 * r1)
    r2 = c.update(2.0, 0.02)
    assert r2 == pytest.approx(r1 + 0.02 * (2.0 - 80.0 * r1 - 10.0 * e1))
    # same steady state as the implicit step: k_f e = Δf, ė = 0
    for disc in ("explicit-correction", "implicit"):
        a = AdmittanceC(AdmittanceCParams(discretisation=disc), capped=False)
        for _ in range(20000):
            a.update(1.0, 0.02)
        assert a.error == pytest.approx(0.1, rel=1e-6) and abs(a.rate) < 1e-9
    with pytest.raises(ValueError, match="discretisation"):
        AdmittanceCParams(discretisation="trapezoid")


def test_controller_speed_caps_off_lifts_the_twist_and_correction_caps() -> None:
    off = SpeedLimits(0.01, 0.01, enabled=False)
    v, w = off.apply(np.array([1.0, 0, 0]), np.array([0, 2.0, 0]))
    assert v[0] == 1.0 and w[1] == 2.0
    on = ContactMotion.from_params(AdmittanceCParams(max_speed=0.05), SpeedLimits())
    free = ContactMotion.from_params(AdmittanceCParams(max_speed=0.05), off)
    assert on.admittance.capped and not free.admittance.capped
    assert on.admittance.update(1000.0, 0.02) == pytest.approx(0.05)
    assert free.admittance.update(1000.0, 0.02) > 0.05


# ---------------------------------------------------------------- offline reference playback
def test_reference_playback_pulls_back_to_the_reference_of_the_current_time() -> None:
    demo = straight_demo(n=51, length=0.1, duration=2.0)  # along x, tool z = base z
    ff = OfflinePlanner.from_demo(demo, mode="feed-forward")
    ref = OfflinePlanner.from_demo(demo, mode="reference", feedback_gain=5.0)
    for pl in (ff, ref):
        pl.reset(demo.positions[0], demo.quaternions[0])
        for _ in range(25):  # 0.5 s
            pl.step(demo.positions[0], demo.quaternions[0], 0.02)
    p_ref, q_ref, _ = ref.reference(ref.time)
    off = np.array([0.0, 0.02, 0.03])  # 2 cm aside, 3 cm along the tool axis
    q_off = quat_mul(quat_from_rotvec([0.0, 0.0, 0.1]), q_ref)
    a = ff.step(p_ref + off, q_off, 0.02)
    b = ref.step(p_ref + off, q_off, 0.02)
    v_demo = np.asarray(a.linear_velocity)
    np.testing.assert_allclose(
        b.linear_velocity, v_demo + 5.0 * np.array([0.0, -0.02, 0.0]), atol=1e-9
    )  # no feedback along the tool axis (admittance C's)
    np.testing.assert_allclose(b.angular_velocity, [0.0, 0.0, -0.5], atol=1e-6)
    np.testing.assert_allclose(b.position, p_ref + off + 0.02 * np.asarray(b.linear_velocity))
    capped = OfflinePlanner.from_demo(demo, mode="reference", max_linear_speed=0.01)
    capped.reset(demo.positions[0], demo.quaternions[0])
    s = capped.step(demo.positions[0] + [0.0, 0.1, 0.0], demo.quaternions[0], 0.02)
    assert np.linalg.norm(s.linear_velocity) == pytest.approx(0.01)
    with pytest.raises(ValueError, match="mode"):
        OfflinePlanner.from_demo(demo, mode="replay")


# ---------------------------------------------------------------- scenarios and pipelines
def test_hold_times_scaled_to_the_demo_and_the_start_pose(demo) -> None:
    sc = ScenarioConfig(
        interactions=[InteractionSpec(0.4, (0.0, 0.0, -0.05), 1.0, 0.25)], hold_times="demo"
    )
    (spec,) = sc.interactions_for(12.0)
    assert spec.hold_time == pytest.approx(3.0) and spec.pull_time == 1.0 and spec.at == 0.4
    assert ScenarioConfig(interactions=sc.interactions).interactions_for(12.0)[0].hold_time == 0.25
    assert ScenarioConfig().in_contact
    moved = ScenarioConfig(
        start_offset=0.04, start_shift=(0.03, 0.0, 0.0), start_rotation=(0.1, 0.1, 0.1)
    )
    assert not moved.in_contact and not ScenarioConfig(start_shift=(0.0, 0.01, 0.0)).in_contact
    p, q = start_pose(demo, moved)
    r = rotation_matrix(demo.quaternions[0])
    np.testing.assert_allclose(p, demo.positions[0] - 0.04 * r[:, 2] + 0.03 * r[:, 0])
    assert float(angular_distance(q, demo.quaternions[0])) == pytest.approx(math.sqrt(0.03))
    with pytest.raises(ValueError, match="hold_times"):
        ScenarioConfig(hold_times="min")


def test_dmp_interaction_gains_are_the_papers_in_both_pipelines() -> None:
    for name in ("layup", "paper"):
        s = load_reproduce_settings(
            load_pipeline(REPO / "pipelines" / f"{name}.toml"), "interaction"
        )
        dmp = planners.get("dmp").own_interaction_gains
        ds = planners.get("ds").own_interaction_gains
        assert s.interaction.admittance_for(dmp).mass == (0.4, 0.4, 0.4, 0.04, 0.04, 0.04)
        assert s.interaction.admittance_for(ds).mass == (0.8, 0.8, 0.8, 0.1, 0.1, 0.1)
        assert s.scenario.hold_times == "demo"
        # the second pull goes forward along the motion (+y tool): release ahead of the grab
        assert s.scenario.interactions[1].pull[1] > 0 > s.scenario.interactions[0].pull[1]
    assert InteractionParams().admittance_for(True) == InteractionParams().admittance


def test_paper_pipeline_turns_every_switch_off_and_layup_every_switch_on() -> None:
    layup = pipeline_toml.load(REPO / "pipelines" / "layup.toml")
    paper = pipeline_toml.load(REPO / "pipelines" / "paper.toml")
    for sw in switch_table.SWITCHES:
        assert switch_table.state(layup, sw) == "on", sw.name
        assert switch_table.state(paper, sw) == "off", sw.name
    # and they differ in nothing else but the plant: paper mode runs the UR plant (the
    # [realism] tables), the project's pipeline the ideal cell
    assert "realism" in paper and "realism" not in layup
    paper = {k: v for k, v in paper.items() if k != "realism"}
    for sw in switch_table.SWITCHES:
        paper = pipeline_toml.with_value(paper, sw.key, pipeline_toml.get(layup, sw.key))
    assert paper == layup
    # every key of the [fit] table (the DS's form, read by fit --pipeline) is a fit switch
    fit_keys = {f"fit.{f.name}" for f in dataclasses.fields(DSFitTable)}
    assert {sw.key for sw in switch_table.SWITCHES if sw.fit} == fit_keys
    assert all(sw.key.startswith("fit.") == sw.fit for sw in switch_table.SWITCHES)
    settings = load_reproduce_settings(load_pipeline(REPO / "pipelines" / "paper.toml"), "nominal")
    assert settings.reproduce.command_base == "measured"
    assert settings.admittance_c.discretisation == "explicit-correction"
    assert settings.reproduce.resume_gate == 0.0


def test_pipeline_toml_writes_what_it_reads(tmp_path: Path) -> None:
    data = pipeline_toml.load(REPO / "pipelines" / "layup.toml")
    out = pipeline_toml.write(
        pipeline_toml.with_value(data, "supervisor.release_dwell", 0.0), tmp_path / "p.toml"
    )
    back = tomllib.loads(out.read_text())
    assert back["supervisor"]["release_dwell"] == 0.0
    assert back == pipeline_toml.with_value(data, "supervisor.release_dwell", 0.0)
    load_reproduce_settings(load_pipeline(out), "interaction")  # a valid pipeline
    gone = pipeline_toml.with_value(data, "reproduce.resume_gate", pipeline_toml.ABSENT)
    assert "resume_gate" not in gone["reproduce"]


# ---------------------------------------------------------------- metric windows
def test_the_papers_windows_beside_ours() -> None:
    demo = straight_demo()
    n = 60
    t = np.arange(n) * 0.05
    pos = np.stack([np.linspace(0.4, 0.5, n), np.zeros(n), np.full(n, 0.15)], axis=1)
    pos[20:30, 2] += 0.02  # held 2 cm off the path
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    sub = np.full(n, int(Subtask.EXECUTE))
    sub[20:30] = int(Subtask.INTERACTION)
    sub[30:35] = int(Subtask.REACH)
    fn = np.full(n, 10.0)
    fd = np.full(n, 10.0)
    fn[0] = 15.0  # the beginning of motion (left out by both maxima)
    fn[20:35] = 0.0  # held, then reaching: 10 N short
    fn[36] = 14.0  # just after the recontact (left out only by ours)
    df = run_frame(pos, quat, t, sub, fn, fd)
    ev = events_frame([])
    m = compute_run_metrics(df, ev, demo)
    assert m["max_force_error_n"] == pytest.approx(0.0)
    assert m["max_force_error_motion_start_n"] == pytest.approx(4.0)
    # whole process outside the hold: the reach's 10 N errors count, the hold's do not
    outside = np.r_[
        np.full(1, 5.0), np.zeros(19), np.full(5, 10.0), np.zeros(1), [4.0], np.zeros(n - 37)
    ]
    assert m["force_rmse_process_n"] == pytest.approx(math.sqrt(np.mean(outside**2)))
    assert m["position_max_all_m"] == pytest.approx(0.02, abs=1e-9)
    assert m["position_rmse_all_m"] == pytest.approx(math.sqrt(10 * 0.02**2 / n), rel=1e-6)
    assert m["position_rmse_outside_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["position_max_m"] == pytest.approx(0.0, abs=1e-9)  # ours: execute only


# ---------------------------------------------------------------- compare side by side
def test_compare_side_by_side_puts_two_pipelines_in_one_table(tmp_path: Path) -> None:
    a = [
        make_run_dir(
            tmp_path / f"a{i}", "ds", "nominal", seed=i, overrides={"force_rmse_n": 0.5 + 0.1 * i}
        )
        for i in range(2)
    ]
    b = [
        make_run_dir(
            tmp_path / f"b{i}",
            "ds",
            "nominal",
            seed=i,
            pipeline_sha256="f" * 64,
            overrides={"force_rmse_n": 2.0 + 0.2 * i},
        )
        for i in range(2)
    ]
    out = tmp_path / "side.md"
    runner = CliRunner()
    res = runner.invoke(cli, ["compare", *map(str, a + b), "-o", str(out)])
    assert res.exit_code == 1 and "different pipelines" in res.output
    res = runner.invoke(
        cli,
        [
            "compare",
            *map(str, a + b),
            "-o",
            str(out),
            "--side-by-side",
            "--csv",
            str(tmp_path / "s.csv"),
        ],
    )
    assert res.exit_code == 0, res.output
    md = out.read_text()
    line = next(ln for ln in md.splitlines() if ln.startswith("| ds | nominal | 2 / 0 | 2 / 0"))
    assert "| 0.55 ± 0.07 | 2.10 ± 0.14 |" in line  # force RMSE of each chain, side by side
    assert "(layup@aaaaaaaa)" in md and "(layup@ffffffff)" in md
    res = runner.invoke(
        cli,
        [
            "compare",
            *map(str, a + b),
            "-o",
            str(out),
            "--side-by-side",
            "--golden",
            str(tmp_path / "g.toml"),
        ],
    )
    assert res.exit_code == 2 and "one chain at a time" in res.output

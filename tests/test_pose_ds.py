"""The pose DS: reproduction, displaced starts, perturbations, caps, signs, model files."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ds_fixtures import make_demo, path_errors

from posedyn_cli.geometry.quaternion import (
    angular_distance,
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    quat_power,
    rotvec_from_quat,
)
from posedyn_cli.io.model_file import load_model
from posedyn_cli.learning.pose_ds import PoseDSModel, PoseDSSettings, fit_pose_ds
from posedyn_cli.learning.rollout import Perturbation, rollout

SHAPES = ("wave", "corner", "arc")


@pytest.fixture(scope="module")
def models() -> dict[str, tuple[PoseDSModel, tuple]]:
    out = {}
    for i, shape in enumerate(SHAPES):
        demo = make_demo(shape, seed=20 + i)
        t, p, q, f = demo
        out[shape] = (fit_pose_ds(t, p, q, f), demo)
    return out


@pytest.mark.parametrize("shape", SHAPES)
def test_reproduces_the_demo_from_its_start(models, shape) -> None:
    model, (t, p, q, _) = models[shape]
    ro = rollout(model.planner(), p[0], q[0], 0.02, max_time=2 * t[-1])
    assert ro.done
    d, a = path_errors(p, q, ro.positions, ro.quaternions)
    assert np.sqrt(np.mean(d**2)) <= 0.5e-3
    assert math.degrees(np.sqrt(np.mean(a**2))) <= 0.2
    # in step with the demo samples: (N-1) in the latent speed
    k = len(ro.t)
    assert np.abs(ro.demo_index - np.arange(k)).max() < 1e-6


def test_latent_orientation_error_stays_zero_and_feedforward_sign(models) -> None:
    model, (t, p, q, _) = models["corner"]
    pl = model.planner(max_angular_speed=5.0)  # the demo's noise peaks above the default cap
    ro = rollout(pl, p[0], q[0], 0.02, max_time=t[-1])
    xa = np.stack([ro.latent[f"latent_{c}"] for c in "xyz"], 1)
    qa = np.stack([ro.latent[f"latent_q{c}"] for c in "wxyz"], 1)
    tpar = model.line_parameter(xa)
    g2 = quat_power(quat_from_rotvec(model.rot_b1), tpar)
    assert np.degrees(angular_distance(qa, g2)).max() < 1e-6
    # the continuous feed-forward omega_r = rotvec(q_B1) * dt/dt (t decreasing) matches the
    # latent angular velocity along the demo: sign and factor
    w = rotvec_from_quat(quat_mul(qa[1:], quat_conj(qa[:-1]))) / 0.02
    w_r = model.rot_b1[None, :] * (np.diff(tpar) / 0.02)[:, None]
    assert np.abs(w - w_r).max() < 1e-6 * max(1.0, np.abs(w_r).max())


@pytest.mark.parametrize("shape", SHAPES)
def test_twenty_random_starts(models, shape) -> None:
    model, (t, p, q, _) = models[shape]
    pl = model.planner()
    rng = np.random.default_rng(100)
    for _ in range(20):
        sp = p[0] + rng.uniform(-0.1, 0.1, 3)
        rv = rng.normal(size=3)
        rv *= math.radians(rng.uniform(0.0, 45.0)) / np.linalg.norm(rv)
        sq = quat_mul(quat_from_rotvec(rv), q[0])
        ro = rollout(pl, sp, sq, 0.02, max_time=2.0 * t[-1])
        assert ro.done, "did not reach the end within twice the demo duration"
        assert np.linalg.norm(ro.positions[-1] - p[-1]) < 3e-3
        assert math.degrees(angular_distance(ro.quaternions[-1], q[-1])) < 1.0
        assert np.linalg.norm(ro.linear_velocity, axis=1).max() <= pl.max_linear_speed + 1e-12
        assert np.linalg.norm(ro.angular_velocity, axis=1).max() <= pl.max_angular_speed + 1e-9
        d, _ = path_errors(p, q, ro.positions, ro.quaternions)
        assert d[len(d) // 2 :].max() < 2e-3


def test_perturbations_stop_and_push() -> None:
    t, p, q, f = make_demo("wave", n=2000, seed=7)
    pl = fit_pose_ds(t, p, q, f).planner()
    pert = (
        Perturbation("stop", 10.0, 15.0, np.zeros(6)),
        Perturbation("push", 25.0, 30.0, np.array([0.05, -0.03, 0.03, 0.2, 0.0, 0.15])),
    )
    ro = rollout(pl, p[0], q[0], 0.02, pert, max_time=3 * t[-1])
    assert ro.done
    held = (ro.t >= 10.0) & (ro.t < 15.0)
    assert np.ptp(ro.positions[held], axis=0).max() == 0.0
    # the DS waits: progress does not advance while held
    assert np.ptp(ro.demo_index[held]) < 1e-9
    d, _ = path_errors(p, q, ro.positions, ro.quaternions)
    assert d[(ro.t > 27.0) & (ro.t < 30.0)].max() > 0.03  # really pushed away
    assert d[ro.t >= 35.0].max() < 1e-3


def test_planning_period_may_differ_from_the_demo_period(models) -> None:
    model, (t, p, q, _) = models["wave"]
    for dt in (0.005, 0.04):
        ro = rollout(model.planner(), p[0], q[0], dt, max_time=2 * t[-1])
        assert ro.done
        d, a = path_errors(p, q, ro.positions, ro.quaternions)
        assert np.sqrt(np.mean(d**2)) <= 0.5e-3
        assert abs(ro.t[-1] - t[-1]) < 0.15 * t[-1]


def test_caps_are_configurable_and_held(models) -> None:
    model, (t, p, q, _) = models["arc"]
    pl = model.planner(max_linear_speed=0.02, max_angular_speed=0.1)
    ro = rollout(
        pl, p[0] + 0.05, quat_mul(quat_from_rotvec([0.5, 0, 0]), q[0]), 0.02, max_time=10 * t[-1]
    )
    assert ro.done
    assert np.linalg.norm(ro.linear_velocity, axis=1).max() <= 0.02 + 1e-12
    assert np.linalg.norm(ro.angular_velocity, axis=1).max() <= 0.1 + 1e-9
    with pytest.raises(ValueError):
        model.planner(max_linear_speed=0.0)


def test_step_outputs_are_consistent(models) -> None:
    model, (t, p, q, _) = models["corner"]
    pl = model.planner()
    sp = p[100] + np.array([0.01, -0.02, 0.005])
    sq = quat_mul(quat_from_rotvec([0.1, 0.2, 0.0]), q[100])
    st = pl.step(sp, sq, 0.02)
    np.testing.assert_allclose(st.position, sp + st.linear_velocity * 0.02, atol=1e-12)
    w = rotvec_from_quat(quat_mul(st.quaternion, quat_conj(sq))) / 0.02
    np.testing.assert_allclose(st.angular_velocity, w, atol=1e-9)
    assert abs(np.linalg.norm(st.quaternion) - 1.0) < 1e-12
    assert not st.done
    end = pl.step(p[-1], q[-1], 0.02)
    assert end.done
    assert end.demo_index == pytest.approx(len(t) - 1)
    with pytest.raises(ValueError):
        pl.step(sp, sq, 0.0)


def test_desired_force_from_the_smoothed_profile(models) -> None:
    model, (t, p, q, f) = models["wave"]
    pl = model.planner()
    vals = model.force.values
    clean = make_demo("wave", seed=20, noise=False)[3]
    assert np.sqrt(np.mean((vals - clean) ** 2)) < 0.3  # noise 1 N, smoothed
    assert pl.desired_force(10.4) == vals[10]
    assert pl.desired_force(-3.0) == vals[0]
    assert pl.desired_force(1e9) == vals[-1]
    st = pl.step(p[250], q[250], 0.02)
    assert st.demo_index == pytest.approx(250, abs=0.5)
    no_force = fit_pose_ds(t, p, q, None, PoseDSSettings()).planner()
    assert no_force.desired_force(5.0) == 0.0


def test_model_file_round_trip(models, tmp_path) -> None:
    model, (t, p, q, _) = models["corner"]
    path = model.save(tmp_path / "m.npz", {"command": "test"})
    mf = load_model(path, {"model-ds": 1})
    assert mf.meta["settings"]["p_ratio"] == model.settings.p_ratio
    assert mf.meta["stats"]["n_maps"] == model.h1.n_maps
    again = PoseDSModel.from_model_file(mf)
    a = model.planner().step(p[5] + 0.01, q[5], 0.02)
    b = again.planner().step(p[5] + 0.01, q[5], 0.02)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.quaternion, b.quaternion)
    np.testing.assert_array_equal(again.force.values, model.force.values)


def test_model_codec_round_trip_and_refusals(models) -> None:
    from dataclasses import replace

    from posedyn_cli.errors import DataError
    from posedyn_cli.io.model_codecs import ds_from_file, ds_to_file

    model, _ = models["corner"]
    content = ds_to_file(model.fields(), {"command": "test"})
    assert content.kind == "model-ds" and content.version == 1
    assert content.meta["command"] == "test" and content.meta["method"] == "ds"
    assert content.meta["force_lam"] == model.force.lam
    back = ds_from_file(content)
    for key, value in model.fields().items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(np.asarray(back[key]), value, err_msg=key)
    assert back["settings"] == model.fields()["settings"] and back["stats"] == model.stats
    # without a force: no force arrays, and none read back
    plain = {**model.fields(), "force_values": None, "force_raw": None, "force_lam": None}
    content = ds_to_file(plain, {})
    assert "force_smoothed" not in content.arrays and content.meta["force_lam"] is None
    assert ds_from_file(content)["force_values"] is None
    with pytest.raises(DataError, match="expected 'model-ds' version 1"):
        ds_from_file(replace(content, version=2))
    with pytest.raises(DataError, match="lacks array\\(s\\) g1_coef"):
        ds_from_file(
            replace(content, arrays={k: v for k, v in content.arrays.items() if k != "g1_coef"})
        )
    with pytest.raises(DataError, match="not tables"):
        ds_from_file(replace(content, meta={**content.meta, "settings": [1, 2]}))
    forced = ds_to_file(model.fields(), {})
    with pytest.raises(DataError, match="bad force_lam"):
        ds_from_file(replace(forced, meta={**forced.meta, "force_lam": "smooth"}))


def test_settings_and_degenerate_demo_are_rejected() -> None:
    with pytest.raises(ValueError):
        PoseDSSettings(beta=0.5)
    with pytest.raises(ValueError):
        PoseDSSettings(p_ratio=0.5)
    t, p, q, _ = make_demo("wave", n=50, seed=1)
    p = p.copy()
    p[-1] = p[0]
    with pytest.raises(ValueError, match="starts where it ends"):
        fit_pose_ds(t, p, q)


def _progress_before_rejoin(model: PoseDSModel, demo: tuple, gate: float) -> float:
    """Demo path length (m) the progress covers from a 5 cm mid-way displacement until the
    rollout is back within 2 mm of the path."""
    t, p, q, _ = demo
    i0 = len(t) // 2
    tan = p[i0 + 1] - p[i0 - 1]
    off = np.cross(tan, [0.0, 0.0, 1.0])
    ro = rollout(
        model.planner(resume_gate=gate),
        p[i0] + 0.05 * off / np.linalg.norm(off),
        q[i0],
        0.02,
        max_time=3.0 * t[-1],
    )
    assert ro.done
    d, _ = path_errors(p, q, ro.positions, ro.quaternions)
    k = int(np.argmax(d < 2e-3))
    assert k > 0 and d[k:].max() < 2e-3  # rejoined for good
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    s = np.interp(ro.demo_index[[0, k]], np.arange(len(t)), arc)
    return float(s[1] - s[0])


@pytest.mark.parametrize("shape", SHAPES)
def test_resume_gate_returns_first_then_resumes(models, shape) -> None:
    model, demo = models[shape]
    assert model.settings.resume_gate > 0.0  # on by default
    gated = _progress_before_rejoin(model, demo, model.settings.resume_gate)
    paper = _progress_before_rejoin(model, demo, 0.0)
    assert gated <= 0.02
    assert paper > 0.03  # the paper's DS keeps progressing while it returns
    with pytest.raises(ValueError, match="resume_gate"):
        model.planner(resume_gate=-1.0)
    with pytest.raises(ValueError, match="resume_gate"):
        PoseDSSettings(resume_gate=float("nan"))

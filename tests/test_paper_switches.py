"""The paper's printed forms behind the switches of docs/paper-mode.md (issue 20, item 5).

Each printed form is checked against its equation on a case small enough to work out by
hand, and each switch is shown to reach the code: a fit or a step with it differs from one
without. The runs in the cell are in ``test_paper_switch_runs.py``.

- g1/g2 iterative (eq. 10): :func:`rotation_point` composes ``exp(k_j(x) u_j)``;
  the iterative fit matches eq. 9's ``q_A`` and ``q_B``.
- γ1's count (eq. 12): ``v0 = ‖x_1‖ / (n Δt)`` and the radius ``‖x_1‖ / n``, n = N or N − 1.
- P (eq. 11): ``a = 1`` is ``P = −I``, the step ``x ← (1 − c) x``.
- start pin: h1 matches the start exactly only with it; the origin is pinned either way.
- eq. 13: the force of the nearest demo sample, whatever the planner's index.
- interaction wrench and the whole ``paper.toml``: the printed forms are what it reads.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from ds_fixtures import make_demo

from posedyn_cli import planners
from posedyn_cli.cli import cli
from posedyn_cli.config import load_pipeline
from posedyn_cli.errors import DataError
from posedyn_cli.geometry.quaternion import (
    angular_distance,
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    quat_power,
)
from posedyn_cli.interfaces.planner import PlannerStep
from posedyn_cli.io.model_codecs import ds_to_file, write_model_file
from posedyn_cli.io.trajectory import Trajectory, pose_frame
from posedyn_cli.learning.models import load_model
from posedyn_cli.learning.nearest_force import NearestDemoForce, nearest_sample
from posedyn_cli.learning.pose_ds import PoseDSSettings, fit_pose_ds
from posedyn_cli.learning.pose_ds_step import (
    OUT_INDEX,
    OUT_POS,
    OUT_SIZE,
    rotation_point,
    step_kernel,
)
from posedyn_cli.learning.rotation_maps import fit_rotation_maps
from posedyn_cli.learning.settings import DSFitTable, FitSettings
from posedyn_cli.planners.method import RunOptions
from posedyn_cli.stages.fit import fit_table
from posedyn_cli.task.config import load_reproduce_settings

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "pipelines" / "paper.toml"
LAYUP = REPO / "pipelines" / "layup.toml"
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
DT = 0.02


@pytest.fixture(scope="module")
def wave() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    return make_demo("wave", n=300, seed=4)


# ---------------------------------------------------------------- g1/g2 by the iterative method
def test_a_rotation_map_turns_by_the_gaussian_weight_and_maps_compose_in_order() -> None:
    u1 = np.array([0.0, 0.0, 0.4])
    u2 = np.array([0.3, 0.0, 0.0])
    rho = 2.0
    maps = np.array([[0.0, 0.0, 0.0, *u1, rho], [1.0, 0.0, 0.0, *u2, rho]])
    out = np.empty(4)
    # at the first centre: the full first rotation, the second weighted by exp(-rho^2 * 1)
    rotation_point(np.zeros(3), maps, out)
    k = math.exp(-(rho**2))
    expected = quat_mul(quat_from_rotvec(k * u2), quat_from_rotvec(u1))
    assert angular_distance(out, expected) < 1e-12
    # half-way: both weighted by exp(-rho^2 / 4); the later map is applied last (left)
    rotation_point(np.array([0.5, 0.0, 0.0]), maps, out)
    k = math.exp(-(rho**2) / 4)
    expected = quat_mul(quat_from_rotvec(k * u2), quat_from_rotvec(k * u1))
    assert angular_distance(out, expected) < 1e-12
    assert (
        angular_distance(out, quat_mul(quat_from_rotvec(k * u1), quat_from_rotvec(k * u2))) > 1e-3
    )
    # far from both centres: the identity
    rotation_point(np.array([20.0, 0.0, 0.0]), maps, out)
    assert np.allclose(out, IDENTITY, atol=1e-15)


def test_the_iterative_fit_matches_a_turn_along_a_line_and_is_the_identity_far_off() -> None:
    s = np.linspace(0.0, 0.3, 40)
    src = np.stack([s, np.zeros_like(s), np.zeros_like(s)], 1)
    tgt = quat_from_rotvec(np.stack([np.zeros_like(s), np.zeros_like(s), 2.0 * s], 1))
    g = fit_rotation_maps(src, tgt, scale=0.3, settings=FitSettings(n_maps=200))
    assert g.stats["max_error"] < 2e-3  # rad, over 0.6 rad of turn
    assert g.stats["rms_error"] == pytest.approx(
        float(np.sqrt(np.mean(angular_distance(g.at(src), tgt) ** 2))), rel=1e-3
    )
    # 3 m off the line (10 scaled units) every map has decayed
    assert angular_distance(g.at(np.array([0.15, 3.0, 0.0])), IDENTITY) < 1e-9


def test_iterative_g2_matches_eq_9_and_g1_g2_the_demo_orientation(wave) -> None:
    t, pos, quat, _ = wave
    model = fit_pose_ds(t, pos, quat, None, PoseDSSettings(orientation_maps="iterative"))
    assert model.g1_maps is not None and model.g2_maps is not None
    n = len(t)
    ti = (n - 1 - np.arange(n)) / (n - 1)
    xa = ti[:, None] * model.x_a1
    q_end = model.q_end
    qb = quat_mul(quat_conj(q_end), quat)
    qb1 = qb[0] if qb[0, 0] >= 0 else -qb[0]
    # eq. 9: q_A = q_B,1^t on the latent line; eq. 10: q_B = g1(x_A) ⊗ g2(x_A)
    assert np.max(angular_distance(model.g2_maps.at(xa), quat_power(qb1, ti))) < 1e-3
    fitted = quat_mul(model.g1_maps.at(xa), model.g2_maps.at(xa))
    assert np.max(angular_distance(fitted, qb)) < math.radians(0.5)
    assert model.stats["orientation_max"] == pytest.approx(
        float(np.max(angular_distance(fitted, qb))), rel=1e-9
    )
    # the spline form is exact at the samples: the two forms are different fits
    spline = fit_pose_ds(t, pos, quat, None, PoseDSSettings())
    assert spline.g1_maps is None and spline.stats["orientation_max"] < 1e-9
    assert model.stats["orientation_max"] > 1e-6


def test_the_iterative_form_reaches_the_step_and_survives_the_model_file(wave, tmp_path) -> None:
    t, pos, quat, force = wave
    it = fit_pose_ds(t, pos, quat, force, PoseDSSettings(orientation_maps="iterative"))
    sp = fit_pose_ds(t, pos, quat, force, PoseDSSettings())
    # 4 cm off the demo path mid-way: the spline's g is constant across the line, the
    # iterative maps decay away from it, so the commanded orientations differ
    off = pos[150] + np.array([0.0, 0.0, 0.04])
    a = it.planner(max_linear_speed=10.0, max_angular_speed=10.0).step(off, quat[150], DT)
    b = sp.planner(max_linear_speed=10.0, max_angular_speed=10.0).step(off, quat[150], DT)
    assert angular_distance(a.quaternion, b.quaternion) > 1e-5
    np.testing.assert_allclose(a.position, b.position, atol=1e-12)  # h1 and the DS are shared
    path = it.save(tmp_path / "it.npz")
    back = load_model(path)
    assert back.settings.orientation_maps == "iterative"
    np.testing.assert_array_equal(back.g1_maps.maps, it.g1_maps.maps)
    np.testing.assert_array_equal(back.g2_maps.maps, it.g2_maps.maps)
    c = back.planner(max_linear_speed=10.0, max_angular_speed=10.0).step(off, quat[150], DT)
    np.testing.assert_array_equal(c.quaternion, a.quaternion)
    # a header that says "iterative" without the maps is refused, naming the array
    fields = dict(it.fields(), g1_maps=None, g2_maps=None)
    write_model_file(tmp_path / "bad.npz", ds_to_file(fields, {}))
    with pytest.raises((ValueError, DataError), match="g1_maps is missing"):
        load_model(tmp_path / "bad.npz")


# ---------------------------------------------------------------- eq. 12's count N or N − 1
def _kernel(pos, n_div: float, v0: float, p_ratio: float = 20.0, length: float = 0.2):
    """One step on an identity map (latent = physical, scale 1, no orientation)."""
    out = np.zeros(OUT_SIZE)
    step_kernel(
        np.ascontiguousarray(pos, dtype=np.float64),
        IDENTITY.copy(),
        DT,
        np.zeros((0, 3)),
        np.zeros((0, 3)),
        np.zeros(0),
        np.zeros(0),
        1.0,
        np.zeros(3),
        IDENTITY.copy(),
        np.array([1.0, 0.0, 0.0]),
        length,
        p_ratio,
        v0,
        DT,
        np.zeros(3),
        np.zeros((4, 9, 3)),
        -2.0,
        0.0,
        10.0,
        10.0,
        0.0,
        out,
        n_div,
        9.0,
        0.0,
        np.zeros((0, 7)),
        np.zeros((0, 7)),
    )
    return out


def test_the_radius_of_eq_12_is_the_line_over_the_count() -> None:
    length = 0.2
    s = length / 9.5  # inside ‖x_1‖ / (N − 1) = L/9, outside ‖x_1‖ / N = L/10 (N = 10)
    v0 = 0.05
    inside = _kernel([s, 0.0, 0.0], n_div=9.0, v0=v0)
    outside = _kernel([s, 0.0, 0.0], n_div=10.0, v0=v0)
    assert inside[OUT_POS][0] == pytest.approx(s * math.exp(-1.0), rel=1e-12)  # γ1 = 1/Δt
    assert outside[OUT_POS][0] == pytest.approx(s - v0 * DT, rel=1e-12)  # γ1 = v0 / ‖x‖
    assert inside[OUT_INDEX] == outside[OUT_INDEX] == pytest.approx((1 - s / length) * 9.0)


def _straight(n: int, length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """N evenly spaced samples of a straight stroke: h1 is the identity, so the physical
    step is the latent one."""
    t = np.arange(n) * DT
    pos = np.stack([0.4 + np.linspace(0.0, length, n), np.zeros(n), np.full(n, 0.1)], 1)
    return t, pos, np.tile([0.0, 1.0, 0.0, 0.0], (n, 1))


@pytest.mark.parametrize(("divisor", "count"), [("N-1", 10), ("N", 11)])
def test_the_latent_speed_is_the_line_over_count_periods(divisor: str, count: int) -> None:
    t, pos, quat = _straight(11, 0.02)
    model = fit_pose_ds(t, pos, quat, None, PoseDSSettings(gamma1_divisor=divisor))
    assert model.h1.n_maps == 0  # the demo is its own latent line
    planner = model.planner(max_linear_speed=10.0, max_angular_speed=10.0)
    step = planner.step(pos[0], quat[0], DT)
    # eq. 12: one step of Δt moves ‖x_1‖ / n along the line
    assert np.linalg.norm(step.position - pos[0]) == pytest.approx(0.02 / count, rel=1e-9)


# ---------------------------------------------------------------- P (eq. 11)
def test_p_of_ratio_one_is_minus_the_identity() -> None:
    x = np.array([0.1, 0.03, -0.02])
    v0 = 0.05
    c = v0 * DT / float(np.linalg.norm(x))
    iso = _kernel(x, n_div=9.0, v0=v0, p_ratio=1.0)
    # ẋ = −γ1 x, one Euler step: every component shrinks by the same factor
    np.testing.assert_allclose(iso[OUT_POS], (1.0 - c) * x, rtol=1e-12)
    aligned = _kernel(x, n_div=9.0, v0=v0, p_ratio=20.0)
    assert aligned[OUT_POS][0] == pytest.approx((1.0 - c) * x[0], rel=1e-12)
    assert aligned[OUT_POS][1] == pytest.approx((1.0 - c) ** 20 * x[1], rel=1e-12)


# ---------------------------------------------------------------- the start pin
def test_without_the_start_pin_only_the_origin_is_matched_exactly(wave) -> None:
    t, pos, quat, _ = wave
    few = FitSettings(n_maps=20)  # leaves a residual at the start for the pin to remove
    pinned = fit_pose_ds(t, pos, quat, None, PoseDSSettings(matching=few))
    free = fit_pose_ds(t, pos, quat, None, PoseDSSettings(matching=few, start_pin=False))
    assert pinned.stats["start_error"] < 1e-12
    assert free.stats["start_error"] > 1e-5
    assert pinned.stats["end_error"] == free.stats["end_error"] == 0.0
    assert free.h1.n_maps == pinned.h1.n_maps - 1
    xb0 = pos[0] - pos[-1]
    assert np.linalg.norm(free.h1.forward(pinned.x_a1) - xb0) == pytest.approx(
        free.stats["start_error"]
    )
    np.testing.assert_allclose(free.h1.forward(np.zeros(3)), 0.0, atol=1e-15)


# ---------------------------------------------------------------- eq. 13 at the nearest position
class _Fake:
    """A planner whose own index is always 0 and whose force is 10 × the index."""

    name = "fake"
    has_force = True

    def reset(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        pass

    def step(self, position: np.ndarray, quaternion: np.ndarray, dt: float) -> PlannerStep:
        return PlannerStep(np.zeros(3), np.zeros(3), position, quaternion, 0.0, False)

    def desired_force(self, demo_index: float) -> float:
        return 10.0 * demo_index


def test_eq_13_takes_the_force_of_the_nearest_demo_position() -> None:
    demo = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.02, 0.0, 0.0], [0.03, 0.0, 0.0]])
    planner = NearestDemoForce(_Fake(), demo)
    planner.reset(np.array([0.029, 0.0, 0.0]), IDENTITY)
    assert planner.desired_force(0.0) == 30.0
    step = planner.step(np.array([0.012, 0.004, -0.002]), IDENTITY, DT)
    assert step.demo_index == 0.0  # the planner's own progress is untouched
    assert planner.last_index == 1 and planner.desired_force(step.demo_index) == 10.0
    assert nearest_sample(demo, np.array([0.015, 0.0, 0.0])) == 1  # a tie: the first


def test_the_lookup_reaches_the_ds_and_the_dmp_not_the_offline_playback(wave) -> None:
    t, pos, quat, force = wave
    df = pose_frame(
        t, pos, quat, fx=0 * force, fy=0 * force, fz=force, tx=0 * force, ty=0 * force, tz=0 * force
    )
    demo = Trajectory(df, "demo", {}, {"wrench_frame": "E"})
    ds_model = planners.get("ds").fit(demo, PoseDSSettings(matching=FitSettings(n_maps=20)))
    nearest = RunOptions(force_lookup="nearest")
    ds = planners.get("ds").planner(ds_model, demo, nearest)
    assert isinstance(ds, NearestDemoForce) and ds.model is ds_model
    # from a pose beside sample 200, the DS's own index (the latent line parameter of a
    # pose off the path) and the nearest sample give different forces
    p = pos[200] + np.array([0.0, 0.0, 0.03])
    own = planners.get("ds").planner(ds_model, demo, RunOptions())
    s_own, s_near = own.step(p, quat[200], DT), ds.step(p, quat[200], DT)
    assert s_own.demo_index == s_near.demo_index
    assert ds.desired_force(s_near.demo_index) == pytest.approx(
        ds_model.force.values[ds.last_index]
    )
    assert ds.last_index == nearest_sample(pos, p)
    assert ds.desired_force(s_near.demo_index) != own.desired_force(s_own.demo_index)
    offline = planners.get("offline").planner(None, demo, nearest)
    assert not isinstance(offline, NearestDemoForce)


# ---------------------------------------------------------------- paper.toml and fit --pipeline
def test_paper_toml_reads_the_printed_forms_and_layup_the_projects() -> None:
    assert fit_table(PAPER) == DSFitTable("iterative", "N", 1.0, False)
    assert fit_table(LAYUP) == DSFitTable() == fit_table(None)
    paper = load_reproduce_settings(load_pipeline(PAPER), "interaction")
    layup = load_reproduce_settings(load_pipeline(LAYUP), "interaction")
    assert paper.reproduce.force_lookup == "nearest" and layup.reproduce.force_lookup == "planner"
    assert paper.supervisor.interaction_wrench == "inner"
    assert layup.supervisor.interaction_wrench == "operator"
    # F_in in its own axes: S_in's frame is {J}'s, whose axes {E} shares (shifted along z_J)
    assert paper.supervisor.interaction_frame == "E"


def _demo_file(wave, path: Path) -> Path:
    from posedyn_cli.io.trajectory import write_trajectory

    t, pos, quat, force = wave
    z = 0 * force
    df = pose_frame(t, pos, quat, fx=z, fy=z, fz=force, tx=z, ty=z, tz=z)
    write_trajectory(path, df, kind="demo", wrench_frame="E", meta={"source": "test"})
    return path


def test_fit_takes_the_ds_form_from_the_pipeline_and_an_option_wins(wave, tmp_path) -> None:
    demo = _demo_file(wave, tmp_path / "demo.parquet")
    runner = CliRunner()
    base = ["fit", str(demo), "--method", "ds", "--maps", "20", "--accept", "free"]
    res = runner.invoke(cli, [*base, "--pipeline", str(PAPER), "-o", str(tmp_path / "p.npz")])
    assert res.exit_code == 0, res.output
    assert "orientation maps (iterative): g1" in res.output
    m = load_model(tmp_path / "p.npz")
    s = m.settings
    assert (s.orientation_maps, s.gamma1_divisor, s.p_ratio, s.start_pin) == (
        "iterative",
        "N",
        1.0,
        False,
    )
    res = runner.invoke(
        cli,
        [
            *base,
            "--pipeline",
            str(PAPER),
            "--p-ratio",
            "5",
            "--start-pin",
            "true",
            "-o",
            str(tmp_path / "q.npz"),
        ],
    )
    assert res.exit_code == 0, res.output
    s = load_model(tmp_path / "q.npz").settings
    assert (s.orientation_maps, s.p_ratio, s.start_pin) == ("iterative", 5.0, True)
    res = runner.invoke(cli, [*base, "-o", str(tmp_path / "d.npz")])
    assert res.exit_code == 0, res.output
    assert load_model(tmp_path / "d.npz").settings == PoseDSSettings(
        matching=FitSettings(n_maps=20)
    )


def test_bad_fit_keys_and_strokes_with_iterative_maps_are_usage_errors(wave, tmp_path) -> None:
    demo = _demo_file(wave, tmp_path / "demo.parquet")
    bad = tmp_path / "bad.toml"
    bad.write_text(
        PAPER.read_text()
        .replace('gamma1_divisor = "N"', 'gamma1_divisor = "N+1"')
        .replace("../datasets", str(REPO / "datasets"))
    )
    out = tmp_path / "m.npz"
    res = CliRunner().invoke(cli, ["fit", str(demo), "--pipeline", str(bad), "-o", str(out)])
    assert res.exit_code == 2 and "gamma1_divisor" in res.output and "Traceback" not in res.output
    assert not out.exists()
    res = CliRunner().invoke(
        cli,
        ["fit", str(demo), "--orientation-maps", "iterative", "--strokes", "auto", "-o", str(out)],
    )
    assert res.exit_code == 2 and "orientation_maps" in res.output
    assert not out.exists()

"""The realistic cell's models against their specifications: the servoJ look-ahead tracker,
the RTDE latency queue, the force/torque sensor (noise, drift, low-pass, zeroing, range),
the calibration draw, and the realistic cell behind the Robot interface."""

from __future__ import annotations

import math

import numpy as np
import pytest

from posedyn_cli.config import load_pipeline
from posedyn_cli.errors import ConfigError
from posedyn_cli.sim.calibration import draw_calibration, true_field
from posedyn_cli.sim.ft_sensor import FtSensor
from posedyn_cli.sim.realism_config import CalibrationConfig, SensorConfig, ServoConfig
from posedyn_cli.sim.servo import CommandQueue, LookaheadTracker


def _run_tracker(tr: LookaheadTracker, target, n: int) -> np.ndarray:
    out = []
    for k in range(n):
        tgt = np.array([target(k * tr.period)])
        v = tr.step(tgt - tr.r)
        tr.r = tr.r + v * tr.period
        out.append(tr.r[0])
    return np.array(out)


@pytest.mark.parametrize("lookahead,gain", [(0.1, 300.0), (0.03, 2000.0), (0.2, 100.0)])
def test_tracker_follows_a_ramp_lookahead_time_behind(lookahead: float, gain: float) -> None:
    tr = LookaheadTracker(lookahead, gain, 0.002)
    tr.reset(np.zeros(1))
    speed = 0.5
    r = _run_tracker(tr, lambda t: speed * t, 3000)
    t_end = 2999 * 0.002
    lag = (speed * t_end - r[-1]) / speed
    # one servo period of discretisation on top of the look-ahead
    assert lag == pytest.approx(lookahead, abs=0.0025)


def test_tracker_step_response_matches_the_second_order_model() -> None:
    lookahead, gain = 0.1, 300.0
    tr = LookaheadTracker(lookahead, gain, 0.002)
    assert tr.damping_ratio == pytest.approx(0.5 * 0.1 * math.sqrt(300.0))
    tr.reset(np.zeros(1))
    r = _run_tracker(tr, lambda t: 1.0, 2000)
    t = (np.arange(2000) + 1) * 0.002
    w, z = math.sqrt(gain), tr.damping_ratio
    wd = w * math.sqrt(1 - z * z)
    exact = 1 - np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    assert np.max(np.abs(r - exact)) < 0.02
    assert r[-1] == pytest.approx(1.0, abs=1e-4)
    overshoot = r.max() - 1.0
    expected = math.exp(-math.pi * z / math.sqrt(1 - z * z))
    assert overshoot == pytest.approx(expected, abs=0.01)


def test_tracker_speed_limit() -> None:
    tr = LookaheadTracker(0.03, 2000.0, 0.002, speed_limit=1.0)
    tr.reset(np.zeros(1))
    r = _run_tracker(tr, lambda t: 10.0, 200)
    assert np.max(np.diff(r)) <= 1.0 * 0.002 + 1e-12


def test_command_queue_delivers_after_the_delay_and_holds() -> None:
    q = CommandQueue(0.019 + 2 * 0.002)
    q.reset("a")
    q.send(0.0, "b")
    assert q.at(0.020) == "a"
    assert q.at(0.023) == "b"
    q.send(0.02, "c")
    assert q.at(0.03) == "b"
    assert q.at(0.05) == "c"
    assert q.at(1.0) == "c"


def _sensor(**kw) -> FtSensor:
    cfg = SensorConfig(**{"force_noise": 1.0, "torque_noise": 0.05, **kw})
    return FtSensor(cfg, np.random.default_rng(3))


def test_sensor_noise_has_the_configured_sigma_and_correlation() -> None:
    s = _sensor(cutoff_hz=20.0)
    s.zero(0.0)
    dt = 0.002
    y = np.array([s.read(k * dt, np.zeros(6)) for k in range(1, 40001)])
    y = y - y.mean(axis=0)
    assert np.std(y[:, :3]) == pytest.approx(1.0, rel=0.05)
    assert np.std(y[:, 3:]) == pytest.approx(0.05, rel=0.05)
    tau = 1 / (2 * math.pi * 20.0)
    lag1 = np.mean(y[1:, 0] * y[:-1, 0]) / np.var(y[:, 0])
    assert lag1 == pytest.approx(math.exp(-dt / tau), abs=0.03)


def test_sensor_drift_grows_as_the_configured_random_walk() -> None:
    # many independent sensors idle for 600 s, read every 0.02 s: the spread of the mean
    # offset after T grows as drift * sqrt(T)
    drift = 0.163
    finals = []
    for seed in range(200):
        s = FtSensor(SensorConfig(force_drift=drift, force_bias=4.0), np.random.default_rng(seed))
        s.zero(0.0)
        for k in range(1, 601):
            y = s.read(k * 1.0, np.zeros(6))
        finals.append(y[:3])
    finals = np.array(finals)
    assert np.std(finals) == pytest.approx(drift * math.sqrt(600.0), rel=0.1)
    assert abs(np.mean(finals)) < 0.3  # zeroed: no offset left, only the walk


def test_zeroing_removes_the_offset_but_not_the_load() -> None:
    s = FtSensor(SensorConfig(force_bias=4.0, torque_bias=0.3), np.random.default_rng(1))
    assert np.any(np.abs(s.offset) > 0.1)
    load = np.array([1.0, -2.0, 3.0, 0.1, 0.0, -0.1])
    before = s.read(0.0, load)
    assert np.allclose(before, load + s.offset)
    s.zero(0.0)
    assert np.allclose(s.read(0.01, load), load)


def test_sensor_low_pass_step_response_and_range() -> None:
    s = _sensor(force_noise=0.0, torque_noise=0.0, cutoff_hz=5.0, force_range=50.0)
    s.settle(0.0, np.zeros(6))
    tau = 1 / (2 * math.pi * 5.0)
    step = np.array([10.0, 0, 0, 0, 0, 0])
    y = s.read(tau, step)  # one time constant
    assert y[0] == pytest.approx(10.0 * (1 - math.exp(-1)), rel=1e-9)
    big = np.array([80.0, -80.0, 0, 0, 0, 0])
    for k in range(2, 100):
        y = s.read(k * tau, big)
    assert y[0] == 50.0 and y[1] == -50.0


def test_calibration_draw_statistics_and_true_surface() -> None:
    cfg = CalibrationConfig(
        mold_position=0.001,
        mold_rotation_deg=0.2,
        tcp_position=0.0005,
        surface_rms=0.0006,
        surface_wavelength=0.15,
    )
    draws = [draw_calibration(cfg, s) for s in range(400)]
    t = np.array([d.mold_translation for d in draws])
    r = np.degrees(np.array([d.mold_rotation for d in draws]))
    tcp = np.array([d.tcp_error for d in draws])
    assert np.std(t) == pytest.approx(0.001, rel=0.1)
    assert np.std(r) == pytest.approx(0.2, rel=0.1)
    assert np.std(tcp) == pytest.approx(0.0005, rel=0.1)
    xy = np.random.default_rng(0).uniform(-2, 2, (4000, 2))
    dev = np.concatenate([d.surface_deviation(xy[:100]) for d in draws])
    assert np.sqrt(np.mean(dev**2)) == pytest.approx(0.0006, rel=0.1)
    assert (
        draw_calibration(cfg, 7).mold_translation.tolist()
        == draw_calibration(cfg, 7).mold_translation.tolist()
    )


def test_true_field_is_the_moved_surface() -> None:
    from posedyn_cli.sim.mold_field import MoldField

    x = np.linspace(0.3, 0.7, 81)
    y = np.linspace(-0.3, 0.3, 121)
    gx, gy = np.meshgrid(x, y, indexing="ij")
    nominal = MoldField(x, y, 0.1 + 0.2 * (gx - 0.5) ** 2, "f", "")
    shift = draw_calibration(CalibrationConfig(), 0)
    shift = type(shift)(np.array([0.002, 0.0, 0.001]), np.zeros(3), np.zeros(3), np.zeros((0, 4)))
    real = true_field(nominal, shift)
    inner = (gx > 0.35) & (gx < 0.65)
    expected = 0.1 + 0.2 * (gx - 0.002 - 0.5) ** 2 + 0.001
    # bilinear interpolation of the quadratic on the 5 mm grid: h'' dx^2 / 8 = 1.25e-6 m
    assert np.max(np.abs(real.heights - expected)[inner]) < 2e-6


def test_config_ranges_from_the_ur_rtde_documentation() -> None:
    ServoConfig(lookahead_time=0.03, gain=2000.0)
    with pytest.raises(ValueError, match="lookahead_time"):
        ServoConfig(lookahead_time=0.25)
    with pytest.raises(ValueError, match="gain"):
        ServoConfig(gain=50.0)
    with pytest.raises(ValueError, match="mode"):
        ServoConfig(mode="servoc")


def test_realistic_pipeline_unknown_key_is_a_config_error(tmp_path) -> None:
    from posedyn_cli.sim.setup import realism_from_pipeline

    src = (
        pytest.importorskip("pathlib").Path(__file__).parents[1] / "pipelines" / "realistic.toml"
    ).read_text()
    bad = tmp_path / "p.toml"
    bad.write_text(src.replace("latency_periods = 2", "latency_period = 2"))
    with pytest.raises(ConfigError, match="realism.servo.latency_period"):
        realism_from_pipeline(load_pipeline(bad))


def _layup() -> object:
    from pathlib import Path

    return load_pipeline(Path(__file__).parents[1] / "pipelines" / "layup.toml")


def test_ideal_pipeline_builds_the_ideal_cell() -> None:
    from posedyn_cli.config import section
    from posedyn_cli.sim.cell import Cell
    from posedyn_cli.sim.config import CellConfig
    from posedyn_cli.sim.real_cell import RealisticCell
    from posedyn_cli.sim.setup import cell_for_run

    pl = _layup()
    cell, facts = cell_for_run(pl, section(pl, "cell", CellConfig), seed=1)
    assert type(cell) is Cell and not isinstance(cell, RealisticCell) and facts == {}


def test_realistic_cell_command_arrives_late_and_sensors_are_zeroed() -> None:
    from pathlib import Path

    from posedyn_cli.config import section
    from posedyn_cli.geometry.quaternion import quat_from_matrix
    from posedyn_cli.sim.config import CellConfig
    from posedyn_cli.sim.real_cell import RealisticCell
    from posedyn_cli.sim.setup import cell_for_run

    pl = load_pipeline(Path(__file__).parents[1] / "pipelines" / "realistic.toml")
    cell, facts = cell_for_run(pl, section(pl, "cell", CellConfig), seed=2)
    assert isinstance(cell, RealisticCell)
    assert facts["calibration_tcp_error_mm"] > 0
    q = quat_from_matrix(np.column_stack([[1, 0, 0], [0, -1, 0], [0, 0, -1]]))
    p0 = np.array([0.5, 0.0, float(cell.mold.height(np.array([0.5, 0.0]))) + 0.03])
    cell.reset(p0, q)
    st = cell.read()
    # zeroed unloaded: what is left is one noise sample of each sensor
    assert np.all(np.abs(st.wrench_inner[:3]) < 5 * 1.1667)
    assert np.all(np.abs(st.wrench_outer[:3]) < 5 * 0.0625)
    # a 5 mm step along x: nothing moves during the compute delay + latency (23 ms,
    # more than the 20 ms period), then the look-ahead tracker takes the arm there
    target = p0 + np.array([0.005, 0.0, 0.0])
    cell.command(target, q)
    assert abs(cell.read().position[0] - p0[0]) < 2e-5
    for _ in range(50):
        cell.command(target, q)
    assert cell.read().position[0] == pytest.approx(target[0], abs=3e-4)


def test_every_reading_of_the_realistic_cell_goes_through_its_sensor_models() -> None:
    from pathlib import Path

    from posedyn_cli.config import section
    from posedyn_cli.geometry.quaternion import quat_from_matrix
    from posedyn_cli.sim.config import CellConfig
    from posedyn_cli.sim.setup import cell_for_run

    pl = load_pipeline(Path(__file__).parents[1] / "pipelines" / "realistic.toml")
    cell, _ = cell_for_run(pl, section(pl, "cell", CellConfig), seed=3)
    q = quat_from_matrix(np.column_stack([[1, 0, 0], [0, -1, 0], [0, 0, -1]]))
    p0 = np.array([0.5, 0.0, float(cell.mold.height(np.array([0.5, 0.0]))) + 0.03])
    cell.reset(p0, q)
    seen: dict[str, list[np.ndarray]] = {"in": [], "out": []}
    for name, sensor in (("in", cell.sensor_in), ("out", cell.sensor_out)):
        model = sensor.read

        def spy(t, wrench, model=model, name=name):
            out = model(t, wrench) + 1000.0  # a mark no ideal reading carries
            seen[name].append(out)
            return out

        sensor.read = spy  # type: ignore[method-assign]
    for k in range(1, 6):
        cell.command(p0, q)
        st = cell.read()
        assert len(seen["in"]) == k and len(seen["out"]) == k  # one reading per period
        assert np.array_equal(st.wrench_inner, seen["in"][-1])
        assert np.array_equal(st.wrench_outer, seen["out"][-1])

"""``demo-record --robot`` against the kinematic stand-in of ur_rtde: the demo contract."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.quaternion import matrix_from_quat
from posedyn_cli.io.trajectory import read_trajectory
from posedyn_cli.stages.robot_demo import record_demo_on_robot
from posedyn_cli.stages.robot_run import RobotOptions
from tests.robot_fakes import FakeArm

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "layup.toml"
REFERENCE = REPO / "datasets" / "demos" / "layup-reference.parquet"


def _arm_at_reference(period: float) -> FakeArm:
    ref = read_trajectory(REFERENCE)
    z = matrix_from_quat(ref.quaternions[0])[:, 2]
    return FakeArm(ref.positions[0] - 0.03 * z, ref.quaternions[0], period)


def _record(arm: FakeArm, out: Path, demo: int, **kw: object):
    opts = RobotOptions(host="127.0.0.9", **kw.pop("options", {}))  # type: ignore[arg-type]
    return record_demo_on_robot(
        PIPELINE,
        demo,
        out,
        opts,
        period=arm.period,
        link_factory=lambda host, period: arm.link(host),
        **kw,
    )


def test_demo1_is_recorded_every_period_into_the_demo_contract(tmp_path):
    arm = _arm_at_reference(0.002)
    # a hand pushing along +x_B with 0.1 N: admittance A follows it
    arm.raw_force = lambda: np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]) + arm.bias  # type: ignore[method-assign]
    res = _record(arm, tmp_path / "d1.parquet", 1, duration=0.5, confirm=lambda plan: True)
    d = read_trajectory(res.output, kinds=("demo",))
    assert res.rows == 250 and np.allclose(np.diff(d.t), 0.002)
    assert d.meta["source"] == "robot" and d.meta["sample_period"] == 0.002
    assert d.fields["fx"]["frame"] == "S_in" and "contact_fz" in d.data.columns
    assert d.positions[-1, 0] > d.positions[0, 0] + 1e-4  # moved with the push
    assert arm.calls["zeroFtSensor"] == 1 and arm.calls["servoStop"] == 1


def test_demo2_follows_the_reference_into_the_demo_contract(tmp_path):
    arm = _arm_at_reference(0.01)
    res = _record(arm, tmp_path / "d2.parquet", 2, reference=REFERENCE, confirm=lambda plan: True)
    d = read_trajectory(res.output, kinds=("demo",))
    ref = read_trajectory(REFERENCE)
    assert d.fields["fz"]["frame"] == "E"
    assert d.meta["force_sensor"] == "S_in (single sensor)"
    assert d.t[-1] == pytest.approx(ref.t[-1] - ref.t[0], abs=0.02)
    # the tangent-plane position is the reference's (the fake follows each command)
    i = len(d) // 2
    j = int(np.argmin(np.abs(ref.t - ref.t[0] - d.t[i])))
    z = matrix_from_quat(ref.quaternions[j])[:, 2]
    off = d.positions[i] - ref.positions[j]
    assert np.linalg.norm(off - (off @ z) * z) < 2e-3


def test_demo_record_refusals(tmp_path):
    arm = _arm_at_reference(0.01)
    with pytest.raises(ConfigError, match="--duration"):
        _record(arm, tmp_path / "d1.parquet", 1, confirm=lambda plan: True)
    with pytest.raises(ConfigError, match="--yes"):
        _record(arm, tmp_path / "d1.parquet", 1, duration=1.0)
    res = _record(arm, tmp_path / "d1.parquet", 1, duration=1.0, options={"dry_run": True})
    assert res.rows == 0 and not (tmp_path / "d1.parquet").exists() and arm.motions() == 0

    def stop(n: int) -> None:
        if n == 20:
            arm.protective = True

    arm.on_motion = stop
    with pytest.raises(DataError, match="protective stop"):
        _record(arm, tmp_path / "d1.parquet", 1, duration=1.0, confirm=lambda plan: True)
    assert not (tmp_path / "d1.parquet").exists()

"""Behaviour of the learning modules that mutation testing found unchecked.

Model-file dispatch of :mod:`posedyn_cli.learning.models` (``plan`` reads the demo facts of
a model without building its planner), checked on small fitted models.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from ds_fixtures import make_demo

from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.io.model_codecs import DMP_VERSION, DS_VERSION
from posedyn_cli.io.model_file import load_model, save_model
from posedyn_cli.io.trajectory import Trajectory, pose_frame
from posedyn_cli.learning.dmp_fit import fit_dmp
from posedyn_cli.learning.force_profile import ForceProfile, demo_force_profile
from posedyn_cli.learning.model_checks import (
    MAX_DT,
    MIN_DT,
    UNIT_TOLERANCE,
    check_demo_times,
    check_dt,
    check_unit_quaternions,
)
from posedyn_cli.learning.models import load_model_meta, load_planner
from posedyn_cli.learning.pose_ds import fit_pose_ds
from posedyn_cli.learning.settings import (
    DEFAULT_RESUME_GATE,
    DMP_VARIANTS,
    DmpSettings,
    FitSettings,
    PoseDSSettings,
)


@pytest.fixture(scope="module")
def ds_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, tuple]:
    demo = make_demo("arc", n=200, seed=4)
    t, p, q, f = demo
    path = fit_pose_ds(t, p, q, f).save(tmp_path_factory.mktemp("ds") / "m.npz", {"x": 1})
    return path, demo


@pytest.fixture(scope="module")
def dmp_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, tuple]:
    demo = make_demo("arc", n=200, seed=4)
    t, p, q, _ = demo
    fit = fit_dmp(Trajectory(pose_frame(t, p, q), kind="demo"), n_weights=20)
    return fit.save(tmp_path_factory.mktemp("dmp") / "m.npz", {"x": 2}), demo


@pytest.mark.parametrize("which", ["ds", "dmp"])
def test_model_meta_gives_the_demo_facts(which: str, ds_file, dmp_file) -> None:
    path, (t, p, q, _) = ds_file if which == "ds" else dmp_file
    meta = load_model_meta(path)
    version = DS_VERSION if which == "ds" else DMP_VERSION
    assert meta["method"] == which and meta["kind"] == f"model-{which}"
    assert meta["version"] == version
    assert np.isclose(meta["dt"], t[1] - t[0])
    assert np.isclose(meta["duration"], t[-1] - t[0]) and meta["n_samples"] == len(t)
    assert np.allclose(meta["start_position"], p[0]) and np.allclose(meta["end_position"], p[-1])
    assert np.allclose(np.abs(np.sum(meta["start_quaternion"] * q[0])), 1.0)
    assert np.allclose(np.abs(np.sum(meta["end_quaternion"] * q[-1])), 1.0)
    assert meta["meta"]["x"] == (1 if which == "ds" else 2)


def test_model_meta_rejects_missing_or_inconsistent_demo_arrays(ds_file, tmp_path) -> None:
    model = load_model(ds_file[0], ["model-ds"])
    n = len(model.arrays["demo_t"])
    arrays = dict(model.arrays)
    del arrays["demo_t"]
    broken = save_model(tmp_path / "a.npz", "model-ds", 1, arrays, model.meta)
    with pytest.raises(DataError, match=r"model-ds file lacks array\(s\) demo_t$"):
        load_model_meta(broken)
    arrays = dict(model.arrays)
    arrays["demo_positions"] = arrays["demo_positions"][:-1]
    short = save_model(tmp_path / "b.npz", "model-ds", 1, arrays, model.meta)
    with pytest.raises(DataError, match=rf"'demo_positions' .* shape \({n - 1}, 3\)"):
        load_model_meta(short)
    # one sample in every per-sample array: consistent across the arrays, but the layout's
    # N must be at least 2 (a demo), refused before the data is read
    arrays = {k: v[:1] if v.ndim and v.shape[0] == n else v for k, v in model.arrays.items()}
    single = save_model(tmp_path / "c.npz", "model-ds", 1, arrays, model.meta)
    with pytest.raises(DataError, match=r"'demo_t' .* shape \(1,\): N is 1, expected an integer"):
        load_model_meta(single)
    meta = {k: v for k, v in model.meta.items() if k != "dt"}
    no_dt = save_model(tmp_path / "d.npz", "model-ds", 1, model.arrays, meta)
    with pytest.raises(DataError, match="model-ds file lacks its demo samples or dt"):
        load_model_meta(no_dt)


def test_load_planner_dispatches_and_refuses_foreign_options(ds_file, dmp_file) -> None:
    ds = load_planner(ds_file[0], done_tolerance=0.01)
    dmp = load_planner(dmp_file[0], goal_tolerance=0.01)
    assert type(ds).__name__ != type(dmp).__name__
    with pytest.raises(ConfigError, match="planner option not accepted by a model-ds model"):
        load_planner(ds_file[0], goal_tolerance=0.01)
    with pytest.raises(ConfigError, match="model-dmp"):
        load_planner(dmp_file[0], done_tolerance=0.01)


def test_malformed_ds_model_is_a_data_error(ds_file, tmp_path) -> None:
    model = load_model(ds_file[0], ["model-ds"])
    meta = {k: v for k, v in model.meta.items() if k != "dt"}
    broken = save_model(tmp_path / "m.npz", "model-ds", 1, model.arrays, meta)
    with pytest.raises(DataError, match=r"model-ds file is malformed \(header dt"):
        load_planner(broken)
    arrays = {k: v for k, v in model.arrays.items() if not k.startswith("demo_")}
    broken = save_model(tmp_path / "n.npz", "model-ds", 1, arrays, model.meta)
    with pytest.raises(
        DataError,
        match=r"model-ds file lacks array\(s\) demo_t, "
        r"demo_positions, demo_quaternions$",
    ):
        load_planner(broken)


def test_forced_numba_cache_dir_is_made_and_set(tmp_path, monkeypatch) -> None:
    import numba

    from posedyn_cli import jit  # the cache plumbing of every kernel (DS, cell, control)

    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    unwritable = blocker / "cache"
    forced = jit.choose_cache_dir(unwritable, unwritable, None)
    uid = os.getuid() if hasattr(os, "getuid") else 0
    assert forced == Path(tempfile.gettempdir()) / f"posedyn-numba-cache-{uid}"
    # NUMBA_CACHE_DIR that cannot be written does not count
    assert jit.choose_cache_dir(unwritable, unwritable, str(unwritable)) == forced
    assert jit.choose_cache_dir(unwritable, unwritable, "") == forced
    assert jit.is_writable_dir(tmp_path / "new" / "deep")  # created on the way
    target = tmp_path / "forced" / "numba"
    seen: list[tuple] = []

    def fake_choose(source_dir, user_dir, env_dir):
        seen.append((source_dir, user_dir, env_dir))
        return target

    monkeypatch.setattr(jit, "choose_cache_dir", fake_choose)
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/some/where")
    monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR)
    assert jit.ensure_cache_dir() == target
    assert target.is_dir() and str(target) == numba.config.CACHE_DIR
    source_dir, user_dir, env_dir = seen[0]
    assert source_dir == Path(jit.__file__).resolve().parent / "__pycache__"
    assert user_dir.name == "numba" and env_dir == "/some/where"
    monkeypatch.setattr(jit, "choose_cache_dir", lambda *a: None)
    numba.config.CACHE_DIR = "unchanged"
    assert jit.ensure_cache_dir() is None and numba.config.CACHE_DIR == "unchanged"


def test_warm_up_runs_the_kernels_and_times_them() -> None:
    from posedyn_cli.learning.ds_kernels import warm_up

    seconds = warm_up()
    assert isinstance(seconds, float) and 0.0 < seconds < 600.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_maps": -1}, r"n_maps is -1, expected an integer in \[0, 10000\]"),
        ({"beta": 0.0}, r"beta is 0.0, expected a number in \(0, 1\]"),
        ({"beta": 1.0 + 1e-9}, r"beta is 1.000000001, expected a number in \(0, 1\]"),
        ({"rho_fraction": 0.0}, r"rho_fraction is 0.0, expected a number in \(0, 1\)"),
        ({"rho_fraction": 1.0}, r"rho_fraction is 1.0, expected a number in \(0, 1\)"),
        ({"tolerance": -1e-12}, r"tolerance is -1e-12, expected a number in \[0, 1\] m"),
        ({"tolerance": float("nan")}, r"tolerance is nan, expected a number in \[0, 1\] m"),
        ({"n_scan": 2}, r"n_scan is 2, expected an integer in \[3, 1000\]"),
        ({"n_golden": -1}, r"n_golden is -1, expected an integer in \[0, 200\]"),
    ],
)
def test_fit_settings_refuse_values_outside_their_ranges(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        FitSettings(**kwargs)


def test_fit_settings_accept_their_boundaries() -> None:
    s = FitSettings(n_maps=0, beta=1.0, rho_fraction=1e-9, tolerance=0.0, n_scan=3, n_golden=0)
    assert (s.n_maps, s.beta, s.n_scan, s.n_golden, s.tolerance) == (0, 1.0, 3, 0, 0.0)
    assert FitSettings(rho_fraction=1.0 - 1e-9).rho_fraction < 1.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"beta": 0.0}, r"beta is 0.0, expected a number in \[-100, 0\) 1/s"),
        ({"p_ratio": 1.0 - 1e-9}, r"p_ratio is 0.999999999, expected a number in \[1, 1000\]"),
        ({"p_ratio": float("nan")}, r"p_ratio is nan, expected a number in \[1, 1000\]"),
        ({"resume_gate": -1e-12}, r"resume_gate is -1e-12, expected a number in \[0, 1\] m"),
        ({"resume_gate": float("inf")}, r"resume_gate is inf, expected a number in \[0, 1\] m"),
        ({"resume_gate": float("nan")}, r"resume_gate is nan, expected a number in \[0, 1\] m"),
    ],
)
def test_pose_ds_settings_refuse_values_outside_their_ranges(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PoseDSSettings(**kwargs)


def test_pose_ds_settings_boundaries_and_the_paper_s_ds() -> None:
    s = PoseDSSettings(beta=-1e-9, p_ratio=1.0, resume_gate=0.0)
    assert (s.p_ratio, s.resume_gate) == (1.0, 0.0)
    # each settings object gets its own matching settings, equal to the defaults
    assert PoseDSSettings().matching == FitSettings()
    assert PoseDSSettings().resume_gate == DEFAULT_RESUME_GATE and DEFAULT_RESUME_GATE > 0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"variant": "joint6"}, "DMP variant 'joint6', expected one of joint7, cartesian"),
        ({"n_weights": 1}, r"n_weights is 1, expected an integer in \[2, 1000\]"),
        ({"n_weights": 2.5}, r"n_weights is 2.5, expected an integer in \[2, 1000\]"),
    ],
)
def test_dmp_settings_refuse_bad_values(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        DmpSettings(**kwargs)


def test_dmp_settings_defaults_are_the_paper_s() -> None:
    # the paper's baseline: seven independent DMPs with 50 basis functions each
    assert DmpSettings() == DmpSettings(variant="joint7", n_weights=50)
    assert DmpSettings(variant="cartesian", n_weights=2).n_weights == 2
    assert set(DMP_VARIANTS) == {"joint7", "cartesian"}


@pytest.mark.parametrize(
    ("value", "ok"),
    [
        (MIN_DT, True),
        (MAX_DT, True),
        ("0.02", True),
        (MIN_DT * (1 - 1e-9), False),
        (MAX_DT * (1 + 1e-9), False),
        (float("nan"), False),
        (float("inf"), False),
    ],
)
def test_check_dt_takes_periods_from_100_khz_to_1_hz(value, ok: bool) -> None:
    if ok:
        assert check_dt(value) == float(value)
    else:
        with pytest.raises(
            ValueError,
            match=r"header dt is .* s, expected a sample period in "
            r"\[1e-05, 1\] s",
        ):
            check_dt(value, "header dt")


def test_check_dt_refuses_what_is_not_a_number() -> None:
    with pytest.raises(
        ValueError, match=r"^dt is None, expected a number of seconds in \[1e-05, 1\] s$"
    ):
        check_dt(None)
    with pytest.raises(
        ValueError, match=r"^dt is 'fast', expected a number of seconds in \[1e-05, 1\] s$"
    ):
        check_dt("fast")
    with pytest.raises(ValueError, match=r"^dt is True, expected a number of seconds"):
        check_dt(True)  # float(True) would be 1 s


def test_check_unit_quaternions_names_the_first_bad_row() -> None:
    q = np.tile([1.0, 0.0, 0.0, 0.0], (5, 1))
    check_unit_quaternions(q, "q")
    q[2, 0] = 1.0 + 0.9 * UNIT_TOLERANCE  # within the tolerance
    check_unit_quaternions(q, "q")
    q[3, 0] = 1.0 + 2.0 * UNIT_TOLERANCE
    q[4, 0] = 0.5
    with pytest.raises(
        ValueError,
        match=r"^demo_q holds a quaternion of norm 1 \(row 3\), "
        "expected unit quaternions$",
    ):
        check_unit_quaternions(q, "demo_q")
    with pytest.raises(ValueError, match=r"norm 0.5 \(row 0\)"):
        check_unit_quaternions(np.array([0.5, 0.0, 0.0, 0.0]), "x")


def test_check_demo_times_rise_strictly() -> None:
    check_demo_times(np.array([0.0, 0.1]))
    with pytest.raises(ValueError, match=r"^demo_t holds 1 sample\(s\), expected at least 2$"):
        check_demo_times(np.array([0.0]))
    with pytest.raises(ValueError, match=r"^demo_t does not rise strictly at sample 3$"):
        check_demo_times(np.array([0.0, 0.1, 0.2, 0.2, 0.1]))
    with pytest.raises(ValueError, match="at sample 1$"):
        check_demo_times(np.array([0.0, -0.1]))


def test_force_profile_smooths_and_looks_up_the_nearest_sample() -> None:
    t = np.linspace(0.0, 2.0, 101)
    rng = np.random.default_rng(0)
    truth = 10.0 + 3.0 * np.sin(np.pi * t)
    raw = truth + rng.normal(0.0, 0.5, t.size)
    gcv = ForceProfile.fit(t, raw)
    # the smoothing parameter chosen by GCV is reported; the raw force is kept as a copy
    assert gcv.lam > 0.0 and np.array_equal(gcv.raw, raw) and gcv.raw is not raw
    assert np.allclose(ForceProfile.fit(t, raw, lam=gcv.lam).values, gcv.values)
    # the smoothed force is closer to the truth than the measurement
    assert np.sqrt(np.mean((gcv.values - truth) ** 2)) < 0.5 * np.sqrt(np.mean((raw - truth) ** 2))
    stiff = ForceProfile.fit(t, raw, lam=1e3)
    assert stiff.lam == 1e3
    assert np.ptp(stiff.values) < np.ptp(gcv.values)  # larger λ is smoother
    assert gcv.at_index(2.4) == gcv.values[2] and gcv.at_index(2.6) == gcv.values[3]
    assert gcv.at_index(-5.0) == gcv.values[0] and gcv.at_index(1e9) == gcv.values[-1]
    assert isinstance(gcv.at_index(0), float)


def test_force_profile_of_a_demo_needs_the_wrench_in_the_tool_frame(tmp_path) -> None:
    t, p, q, f = make_demo("arc", n=80, seed=2)
    zeros = np.zeros_like(f)
    frame = pose_frame(t, p, q, fx=zeros, fy=zeros, fz=f, tx=zeros, ty=zeros, tz=zeros)
    demo = Trajectory(frame, kind="demo")
    prof = demo_force_profile(demo, lam=0.5)
    assert prof is not None and prof.lam == 0.5 and np.array_equal(prof.raw, f)
    assert demo_force_profile(Trajectory(pose_frame(t, p, q), kind="demo")) is None
    in_e = Trajectory(frame, kind="demo", fields={"fx": {"frame": "E"}})
    assert np.array_equal(demo_force_profile(in_e, lam=0.5).values, prof.values)
    in_b = Trajectory(frame, kind="demo", fields={"fx": {"frame": "B"}})
    with pytest.raises(
        DataError,
        match=r"columns fx..tz are in frame 'B', expected the contact "
        r"wrench in \{E\} \(frame 'E'\)",
    ) as err:
        demo_force_profile(in_b, path=tmp_path / "d.parquet")
    assert err.value.path == tmp_path / "d.parquet"


def test_cache_place_in_words(monkeypatch) -> None:
    import numba

    from posedyn_cli.learning import diffeo_jit

    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    assert diffeo_jit.cache_place() == "beside the package sources or in the user cache"
    monkeypatch.setattr(numba.config, "CACHE_DIR", "/tmp/kernels")
    assert diffeo_jit.cache_place() == "in /tmp/kernels"


def _fake_kernel(tmp_path: Path, name: str, index: Path | None):
    """A stand-in for a numba dispatcher: its Python function's file and cache index path."""
    from types import SimpleNamespace

    source = tmp_path / f"{name}.py"
    source.write_text(f"def {name}():\n    pass\n")
    scope: dict = {}
    exec(compile(source.read_text(), str(source), "exec"), scope)  # noqa: S102
    cache = SimpleNamespace(_cache_file=SimpleNamespace(_index_path=index))
    return SimpleNamespace(py_func=scope[name], _cache=cache), source


def test_is_cached_compares_each_index_with_its_source(tmp_path, monkeypatch) -> None:
    import numba

    from posedyn_cli.learning import diffeo_jit, ds_kernels

    monkeypatch.setattr(numba.config, "DISABLE_JIT", False)
    index = tmp_path / "k.nbi"
    index.write_text("")
    kernel, source = _fake_kernel(tmp_path, "kern", index)
    other, _ = _fake_kernel(tmp_path, "other", None)  # never compiled
    monkeypatch.setattr(diffeo_jit, "KERNELS", [kernel])
    os.utime(source, (1000.0, 1000.0))
    os.utime(index, (2000.0, 2000.0))
    assert ds_kernels.is_cached()
    os.utime(index, (1000.0, 1000.0))  # as old as the source: still valid
    assert ds_kernels.is_cached()
    os.utime(index, (999.0, 999.0))  # older than the source: stale
    assert not ds_kernels.is_cached()
    index.unlink()  # the index is gone
    assert not ds_kernels.is_cached()
    monkeypatch.setattr(diffeo_jit, "KERNELS", [other])
    assert not ds_kernels.is_cached()
    assert ds_kernels.is_cached(("kern",))  # only the named kernels are looked at
    assert not ds_kernels.is_cached(("other",))
    monkeypatch.setattr(numba.config, "DISABLE_JIT", True)
    assert ds_kernels.is_cached()

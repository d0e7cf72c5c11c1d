"""Model files bounded before any read, and every header number in its declared range.

The audit's cases (issue 23, case 4) are named tests; the bombs are built here byte by byte
(:mod:`model_bombs`); the peak memory of loading each of them, and of genuine models, is
measured in forked children of one helper process. The Hypothesis part mutates a genuine
fit's header numbers and arrays and checks that a model is loaded or refused with a one-line
:class:`DataError` naming the file (and the key), never another exception.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path
from typing import Any

import model_bombs as bombs
import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from posedyn_cli.cli import cli
from posedyn_cli.errors import DataError
from posedyn_cli.io.model_codecs import DMP_SETTING_RANGES
from posedyn_cli.io.model_file import (
    INFLATION_SLACK,
    MAX_INFLATION,
    MAX_NPY_HEADER_BYTES,
    load_model,
    save_model,
)
from posedyn_cli.learning import models
from posedyn_cli.learning.settings import (
    DT_RANGE,
    FORCE_LAM_RANGE,
    MAP_COUNT_RANGE,
    FitSettings,
    PoseDSSettings,
    field_ranges,
)
from posedyn_cli.ranges import Range

REPO = Path(__file__).resolve().parents[1]
DEMO2 = REPO / "datasets" / "demos" / "layup-demo2.parquet"
KINDS = ["model-ds", "model-dmp"]
#: The requirement: peak memory of loading any model file <= 3x its size on disk + 100 MB.
PEAK_FACTOR, PEAK_SLACK = 3, 100 * 2**20
HYPO = settings(
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def run(args: list[Any]) -> Any:
    return CliRunner().invoke(cli, [str(a) for a in args])


def one_line(res: Any, code: int, *needles: str) -> str:
    """The refused command's single stderr line (exit ``code``, no traceback, no stdout)."""
    assert res.exit_code == code, (res.exit_code, res.output, res.exception)
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert "Traceback" not in res.output and res.stdout == "", res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def refused(path: Path, *needles: str) -> str:
    """The one-line DataError of loading ``path`` (and rebuilding the model)."""
    with pytest.raises(DataError) as e:
        models.load_model(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{path}: "), msg
    for n in needles:
        assert n in msg, (n, msg)
    return msg


@pytest.fixture(scope="module")
def fitted(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """DS and DMP fits of the shipped demo 2."""
    out = tmp_path_factory.mktemp("fits")
    for method in ("ds", "dmp"):
        res = run(["fit", DEMO2, "-o", out / f"{method}.npz", "--method", method])
        assert res.exit_code == 0, res.output
    return {"ds": out / "ds.npz", "dmp": out / "dmp.npz"}


def mutate(src: Path, dst: Path, arrays: dict | None = None, meta: Any = None) -> Path:
    """``src`` rewritten by posedyn's writer, ``arrays`` replaced and ``meta`` applied."""
    m = load_model(src, KINDS)
    a = {**m.arrays, **(arrays or {})}
    mt = json.loads(json.dumps(m.meta))
    if meta is not None:
        meta(mt)
    return save_model(dst, m.kind, m.version, a, mt)


def set_key(path: tuple[str, ...], value: Any):
    def f(meta: dict) -> None:
        node = meta
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value

    return f


# ---------------------------------------------------------------- the audit's named cases


@pytest.fixture(scope="module")
def header_bombs(tmp_path_factory: pytest.TempPathFactory) -> dict[int, Path]:
    """The audit's header bombs: a .npy header declaring 3 GiB and 1 GiB, all of it present."""
    out = tmp_path_factory.mktemp("bombs")
    return {gib: bombs.header_bomb(out / f"h{gib}.npz", gib * 2**30) for gib in (3, 1)}


@pytest.mark.parametrize("gib", [3, 1])
def test_audit_npy_header_declaring_gibibytes_is_refused_before_inflating(
    tmp_path, header_bombs, gib
) -> None:
    # the audit: a 3.2 MB .npz whose .npy header declares 3 GiB took 6.6 GB RSS and 32 s
    bomb = header_bombs[gib]
    out = tmp_path / "p.parquet"
    tic = time.perf_counter()
    res = run(["plan", bomb, "-o", out])
    took = time.perf_counter() - tic
    one_line(res, 1, str(bomb), "'demo_t'", f"{gib * 1024} MiB")
    assert not out.exists()
    assert took < 5.0, took  # refused from the directory, nothing inflated


def test_npy_header_length_is_read_and_refused_before_the_header(tmp_path) -> None:
    # the member's directory entry is modest, so only the .npy length field gives it away
    lead = b"\x93NUMPY\x02\x00" + (3 * 2**30).to_bytes(4, "little")
    member = bombs.deflated("demo_t.npy", bombs.repeated(lead, 0x20, 2**24), file_size=2**20)
    path = bombs.write_zip(
        tmp_path / "m.npz", [bombs.stored("__header__.npy", bombs.header_npy()), member]
    )
    msg = refused(path, "'demo_t' has an unreadable header", "3,221,225,472 bytes")
    assert f"{MAX_NPY_HEADER_BYTES:,}" in msg


def test_audit_two_million_identity_maps_are_refused(tmp_path, fitted) -> None:
    # the audit: 210 KB with K = 2M identity maps made a plan step take 122 ms (21 us normal)
    m = load_model(fitted["ds"], KINDS)
    k = 2_000_000
    arrays = {
        **m.arrays,
        "h1_centers": np.zeros((k, 3)),
        "h1_vectors": np.zeros((k, 3)),
        "h1_rhos": np.ones(k),
    }
    header = json.dumps({"schema": "model-ds/1", "meta": m.meta}).encode()
    path = tmp_path / "k2m.npz"
    np.savez_compressed(path, __header__=np.frombuffer(header, np.uint8), **arrays)
    assert path.stat().st_size < 1_000_000
    out = tmp_path / "p.parquet"
    tic = time.perf_counter()
    res = run(["plan", path, "-o", out])
    one_line(res, 1, str(path))
    assert time.perf_counter() - tic < 5.0 and not out.exists()


@pytest.mark.parametrize("extra", [1, 0])
def test_map_count_is_capped_at_what_fit_can_write(tmp_path, fitted, extra) -> None:
    m = load_model(fitted["ds"], KINDS)
    k = int(MAP_COUNT_RANGE.max) + extra
    arrays = {"h1_centers": np.zeros((k, 3)), "h1_vectors": np.zeros((k, 3)), "h1_rhos": np.ones(k)}
    path = mutate(fitted["ds"], tmp_path / "k.npz", arrays)
    if extra:
        refused(path, "'h1_centers'", f"K is {k}", MAP_COUNT_RANGE.describe())
    else:
        assert models.load_model(path).h1.n_maps == k
    assert m.arrays["h1_rhos"].shape[0] <= MAP_COUNT_RANGE.max


def test_fit_with_the_most_maps_stays_within_the_cap() -> None:
    from posedyn_cli.learning.diffeo import fit_diffeomorphism

    t = np.linspace(0.0, 1.0, 60)
    src = np.stack([t, 0 * t, 0 * t], axis=1)
    tgt = np.stack([t, 0.05 * np.sin(6 * t), 0.02 * t**2], axis=1)
    n_maps = 40
    h = fit_diffeomorphism(src, tgt, FitSettings(n_maps=n_maps, tolerance=0.0))
    assert (
        n_maps
        < h.n_maps
        <= n_maps + (MAP_COUNT_RANGE.max - field_ranges(FitSettings)["n_maps"].max)
    )


@pytest.mark.parametrize(
    ("key", "value", "text"),
    [
        (("settings", "p_ratio"), math.inf, "Infinity"),
        (("settings", "beta"), -math.inf, "-Infinity"),
    ],
)
def test_audit_infinite_header_settings_are_refused_by_key(tmp_path, fitted, key, value, text):
    path = mutate(fitted["ds"], tmp_path / "m.npz", meta=set_key(key, value))
    with open(path, "rb") as fh:  # what the file holds is JSON's Infinity, as in the audit
        np_header = np.load(fh)["__header__"].tobytes().decode()
    assert f'"{key[1]}": {text}' in np_header
    out = tmp_path / "p.parquet"
    res = run(["plan", path, "-o", out])
    line = one_line(res, 1, str(path), f"header settings.{key[1]} is {value!r}")
    assert field_ranges(PoseDSSettings)[key[1]].describe() in line and not out.exists()
    with pytest.raises(DataError, match=f"header settings.{key[1]}"):  # reproduce's loader
        models.load_planner(path)


def test_audit_huge_dmp_weights_print_exactly_one_line(tmp_path, fitted) -> None:
    m = load_model(fitted["dmp"], KINDS)
    path = mutate(fitted["dmp"], tmp_path / "w.npz", {"weights": m.arrays["weights"] * 1e300})
    out = tmp_path / "p.parquet"
    proc = subprocess.run(
        [sys.executable, "-m", "posedyn_cli", "plan", str(path), "-o", str(out)],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert proc.returncode == 1, proc
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "'weights'" in lines[0] and str(path) in lines[0] and not out.exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--start", "1e300,0,0.1,1,0,0,0"], "option --start: x is 1e+300"),
        (["--perturb", "push:1-2:1e300,0,0"], "dx is 1e+300"),
        (["--perturb", "push:1-1.001:0.1,0,0"], "push speed"),
        (["--perturb", "push:1-2:0,0,0,7,0,0"], "rx is 7.0"),
        (["--max-linear-speed", "1e300"], "--max-linear-speed"),
    ],
)
def test_audit_plan_start_and_push_within_physical_ranges(tmp_path, fitted, args, needle) -> None:
    out = tmp_path / "p.parquet"
    one_line(run(["plan", fitted["ds"], "-o", out, *args]), 2, needle)
    assert not out.exists()


def test_plan_accepts_the_ends_of_its_ranges(tmp_path, fitted) -> None:
    out = tmp_path / "p.parquet"
    res = run(
        [
            "plan",
            fitted["ds"],
            "-o",
            out,
            "--start",
            "0.5,0,0.1,1,0,0,0",
            "--perturb",
            "push:1-1.25:0.5,0,0",
            "--max-linear-speed",
            "1",
        ]
    )
    assert res.exit_code == 0, res.output
    assert out.exists()


# ---------------------------------------------------------------- the directory, before any read


@pytest.mark.parametrize(
    ("build", "needle"),
    [
        (lambda p: bombs.shape_bomb(p, (10**9,), claim=False), "would take 7629 MiB"),
        (lambda p: bombs.shape_bomb(p, (30_000_000,), claim=True), "declares 240,000,128 bytes"),
        (lambda p: bombs.shape_bomb(p, (1000,), claim=False), "its member holds 8 bytes"),
        (lambda p: bombs.deflate_bomb(p, 2**29, lie=False), "would take 512 MiB"),
        (lambda p: bombs.deflate_bomb(p, 2**26, lie=False), f"above {MAX_INFLATION}x"),
        (lambda p: bombs.deflate_bomb(p, 2**26, lie=True), "CRC"),
        (lambda p: bombs.member_bomb(p, 100_000), "100,000 members"),
    ],
    ids=[
        "shape-1e9",
        "shape-claimed",
        "shape-short",
        "deflate-512M",
        "deflate-64M",
        "deflate-lie",
        "members",
    ],
)
def test_bombs_are_refused_with_one_line(tmp_path, build, needle) -> None:
    path = build(tmp_path / "bomb.npz")
    refused(path, needle)


# ---------------------------------------------------------------- peak memory of loading

_HELPER = textwrap.dedent(
    """
    import json, os, sys
    import numpy
    from posedyn_cli.errors import DataError
    from posedyn_cli.learning.models import load_model

    def child(path):
        if path:
            try:
                load_model(path)
            except DataError:
                os._exit(3)
        os._exit(0)

    for path in [""] + sys.argv[1:]:
        pid = os.fork()
        if pid == 0:
            child(path)
        _, status, usage = os.wait4(pid, 0)
        print(json.dumps({"path": path, "code": os.waitstatus_to_exitcode(status),
                          "maxrss": usage.ru_maxrss * 1024}), flush=True)
    """
)


def _big_genuine(src: Path, dst: Path, n: int) -> Path:
    """A consistent DS model of ``n`` demo samples (posedyn's writer: large arrays stored)."""
    m = load_model(src, KINDS)
    n0 = m.arrays["demo_t"].shape[0]
    idx = np.arange(n) % n0
    arrays = dict(m.arrays)
    arrays["demo_t"] = np.linspace(0.0, n * 0.002, n)
    for k in ("demo_positions", "demo_quaternions", "force_smoothed", "force_raw"):
        arrays[k] = m.arrays[k][idx]
    arrays["g1_coef"] = m.arrays["g1_coef"][:, idx[: n - 1] % (n0 - 1), :]
    return save_model(dst, m.kind, m.version, arrays, m.meta)


def test_peak_memory_of_loading_any_model_is_bounded_by_its_size(
    tmp_path, fitted, header_bombs
) -> None:
    files = {
        "header-3GiB": header_bombs[3],
        "header-1GiB": header_bombs[1],
        "shape-claimed": bombs.shape_bomb(tmp_path / "s.npz", (30_000_000,), claim=True),
        "deflate-1GiB": bombs.deflate_bomb(tmp_path / "d.npz", 2**30, lie=False),
        "deflate-lie": bombs.deflate_bomb(tmp_path / "dl.npz", 2**30, lie=True),
        "members-1M": bombs.member_bomb(tmp_path / "m.npz", 1_000_000),
        "fit-ds": fitted["ds"],
        "fit-dmp": fitted["dmp"],
        "ds-300k-samples": _big_genuine(fitted["ds"], tmp_path / "big.npz", 300_000),
    }
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, "-c", _HELPER, *map(str, files.values())],
        capture_output=True,
        text=True,
        env=env,
        cwd=REPO,
        check=True,
    )
    rows = [json.loads(line) for line in proc.stdout.splitlines()]
    base = rows[0]["maxrss"]
    report = []
    for (name, path), row in zip(files.items(), rows[1:], strict=True):
        size = path.stat().st_size
        grew = row["maxrss"] - base
        report.append(f"{name}: {size / 2**20:.1f} MiB on disk, +{grew / 2**20:.1f} MiB peak")
        assert grew <= PEAK_FACTOR * size + PEAK_SLACK, report
        assert row["code"] == (0 if name.startswith(("fit-", "ds-")) else 3), (name, row)
    print("\n".join(report))


def test_inflation_bound_keeps_genuine_models(fitted) -> None:
    import zipfile

    for path in fitted.values():
        with zipfile.ZipFile(path) as zf:
            total = sum(i.file_size for i in zf.infolist())
        assert total <= MAX_INFLATION * path.stat().st_size + INFLATION_SLACK
        assert total < 2 * path.stat().st_size  # ... with a wide margin


# ---------------------------------------------------------------- Hypothesis: header numbers


def _ds_keys() -> list[tuple[tuple[str, ...], Range]]:
    keys = [(("dt",), DT_RANGE), (("force_lam",), FORCE_LAM_RANGE)]
    keys += [(("settings", k), r) for k, r in field_ranges(PoseDSSettings).items()]
    keys += [(("settings", "matching", k), r) for k, r in field_ranges(FitSettings).items()]
    return keys


def _dmp_keys() -> list[tuple[tuple[str, ...], Range]]:
    return [(("dmp", k), r) for k, r in DMP_SETTING_RANGES.items()]


#: DMP keys tied to the arrays (the weights' shape, the demo's duration): in range, a file may
#: still be refused for the mismatch.
_TIED = {("dmp", "n_weights"), ("dmp", "execution_time")}


def inside(rng: Range) -> st.SearchStrategy:
    if rng.integer:
        lo = int(rng.min) + (1 if rng.min_open else 0)
        hi = int(rng.max) - (1 if rng.max_open else 0)
        return st.integers(lo, hi)
    return st.floats(
        rng.min, rng.max, exclude_min=rng.min_open, exclude_max=rng.max_open, allow_nan=False
    )


def outside(rng: Range) -> st.SearchStrategy:
    below = st.floats(
        max_value=rng.min, exclude_max=not rng.min_open, allow_nan=False, allow_infinity=True
    )
    above = st.floats(
        min_value=rng.max, exclude_min=not rng.max_open, allow_nan=False, allow_infinity=True
    )
    odd = st.sampled_from([math.nan, math.inf, -math.inf, True, "12", [1.0]])
    out = [below, above, odd]
    if rng.integer:
        out.append(st.floats(rng.min, rng.max).filter(lambda v: not float(v).is_integer()))
    return st.one_of(*out)


def _label(key: tuple[str, ...]) -> str:
    return "header " + ".".join(key)


@settings(HYPO, max_examples=400)
@given(data=st.data())
def test_header_numbers_in_range_load_and_out_of_range_are_refused_by_key(
    fitted, tmp_path_factory, data
) -> None:
    kind = data.draw(st.sampled_from(["ds", "dmp"]), label="kind")
    key, rng = data.draw(st.sampled_from(_ds_keys() if kind == "ds" else _dmp_keys()), label="key")
    ok = data.draw(st.booleans(), label="in range")
    value = data.draw(inside(rng) if ok else outside(rng), label="value")
    path = mutate(fitted[kind], tmp_path_factory.mktemp("h") / "m.npz", meta=set_key(key, value))
    if ok and key not in _TIED:
        models.load_model(path)
    elif ok:
        try:
            models.load_model(path)
        except DataError as exc:
            assert "\n" not in str(exc) and str(path) in str(exc)
    else:
        refused(path, _label(key), rng.describe())


# ---------------------------------------------------------------- Hypothesis: arrays


def _array_mutations(a: np.ndarray) -> st.SearchStrategy:
    shapes = st.lists(st.integers(0, 12), min_size=0, max_size=3).map(tuple)
    return st.one_of(
        shapes.map(lambda s: np.zeros(s)),
        st.sampled_from([np.float32, np.int64, np.uint8, np.float16]).map(lambda t: a.astype(t)),
        st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0]).map(
            lambda v: np.where(np.arange(a.size).reshape(a.shape) == 0, v, a) if a.size else a
        ),
        st.integers(-300, 300).map(lambda e: a * 10.0**e),
        st.just(a[:-1] if a.ndim and a.shape[0] > 1 else a),
        st.just(a.T.copy()),
    )


@settings(HYPO, max_examples=400)
@given(data=st.data())
def test_mutated_arrays_load_or_are_refused_with_one_line(fitted, tmp_path_factory, data) -> None:
    kind = data.draw(st.sampled_from(["ds", "dmp"]), label="kind")
    m = load_model(fitted[kind], KINDS)
    name = data.draw(st.sampled_from(sorted(m.arrays)), label="array")
    with np.errstate(all="ignore"):
        new = data.draw(_array_mutations(m.arrays[name]), label="mutation")
    path = mutate(fitted[kind], tmp_path_factory.mktemp("a") / "m.npz", {name: new})
    try:
        with warnings.catch_warnings():  # a numpy warning would be a second line on stderr
            warnings.simplefilter("error")
            models.load_model(path)
    except DataError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.startswith(f"{path}: "), msg


# ---------------------------------------------------------------- Hypothesis: plan on them


@settings(HYPO, max_examples=30)
@given(data=st.data())
def test_plan_refuses_a_mutated_header_with_exit_1(fitted, tmp_path_factory, data) -> None:
    kind = data.draw(st.sampled_from(["ds", "dmp"]), label="kind")
    key, rng = data.draw(st.sampled_from(_ds_keys() if kind == "ds" else _dmp_keys()), label="key")
    value = data.draw(outside(rng), label="value")
    d = tmp_path_factory.mktemp("p")
    path = mutate(fitted[kind], d / "m.npz", meta=set_key(key, value))
    out = d / "p.parquet"
    one_line(run(["plan", path, "-o", out]), 1, str(path), _label(key))
    assert not out.exists()

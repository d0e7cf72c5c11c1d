"""posedyn ursim without a client: the RTDE codec, the script splitter, the faults, the
command line's refusals (no ur_rtde needed)."""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import pytest

from posedyn_cli.errors import ConfigError
from posedyn_cli.ursim.control_script import command_name, is_control_script, register_offset
from posedyn_cli.ursim.faults import FaultPlan
from posedyn_cli.ursim.ft_stream import format_wrench, parse_wrench
from posedyn_cli.ursim.protocol import (
    HEADER,
    INPUT_TYPES,
    OUTPUT_TYPES,
    Package,
    PackageReader,
    Recipe,
    SafetyMode,
    package,
    parse_names,
    safety_status_bits,
    text_message,
)
from posedyn_cli.ursim.rtde_server import parse_text_message
from posedyn_cli.ursim.script_port import split_programs
from posedyn_cli.ursim.serve import check_host

REPO = Path(__file__).resolve().parents[1]


def test_a_recipe_packs_and_unpacks_its_values_big_endian() -> None:
    names = ["timestamp", "actual_TCP_pose", "robot_mode", "output_int_register_0"]
    r = Recipe.of(1, names, OUTPUT_TYPES)
    assert r.types == ("DOUBLE", "VECTOR6D", "INT32", "INT32")
    data = r.pack([1.5, [1, 2, 3, 4, 5, 6], 7, -2])
    size, kind = HEADER.unpack_from(data)
    assert size == len(data) == 3 + 1 + 8 + 48 + 4 + 4
    assert kind == Package.DATA_PACKAGE and data[3] == 1
    assert struct.unpack(">d", data[4:12])[0] == 1.5
    back = r.unpack(data[4:])
    assert back == {
        "timestamp": 1.5,
        "actual_TCP_pose": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        "robot_mode": 7,
        "output_int_register_0": -2,
    }


def test_an_unknown_variable_is_not_found_and_the_recipe_has_no_codec() -> None:
    r = Recipe.of(1, ["actual_q", "no_such_thing"], OUTPUT_TYPES)
    assert r.types == ("VECTOR6D", "NOT_FOUND") and r.codec is None
    # inputs are only what a client may write
    assert Recipe.of(1, ["actual_q"], INPUT_TYPES).codec is None


def test_the_reader_splits_a_stream_at_any_boundary() -> None:
    stream = package(Package.REQUEST_PROTOCOL_VERSION, b"\x00\x02") + package(
        Package.CONTROL_PACKAGE_START
    )
    reader = PackageReader()
    got = []
    for i in range(len(stream)):
        got += reader.feed(stream[i : i + 1])
    assert got == [
        (Package.REQUEST_PROTOCOL_VERSION, b"\x00\x02"),
        (Package.CONTROL_PACKAGE_START, b""),
    ]
    with pytest.raises(ValueError):
        PackageReader().feed(b"\x00\x01U")


def test_setup_names_drop_ur_rtdes_trailing_comma() -> None:
    assert parse_names(b"timestamp,actual_q,") == ["timestamp", "actual_q"]


def test_the_safety_word_of_a_protective_stop() -> None:
    assert safety_status_bits(SafetyMode.NORMAL) == 1
    assert safety_status_bits(SafetyMode.PROTECTIVE_STOP) & (1 << 2)


def test_programs_are_split_at_their_end_line_and_kept_while_incomplete() -> None:
    text = (
        'def rtde_control():\n  textmsg("RTDE Control Script Loaded")\n'
        "  global reg_offset_int = 24\nend\n"
        'popup("x")\ndef b():\n  sync()\n'
    )
    programs, rest = split_programs(text)
    assert len(programs) == 2 and programs[1] == 'popup("x")'
    assert is_control_script(programs[0]) and register_offset(programs[0]) == 24
    assert rest.lstrip().startswith("def b()")
    programs, rest = split_programs(rest + "end\n")
    assert programs == ["def b():\n  sync()\nend"] and rest == ""
    assert not is_control_script(programs[0])


def test_command_names() -> None:
    assert (
        command_name(24) == "SERVOL" and command_name(0) == "NO_CMD" and command_name(200) == "#200"
    )


def test_the_s_out_line_round_trips() -> None:
    line = format_wrench([1.0, -2.5, 3.25, 0.0, 0.125, -1.0])
    assert line == b"( 1.0000 , -2.5000 , 3.2500 , 0.0000 , 0.1250 , -1.0000 )\n"
    assert list(parse_wrench(line.decode())) == [1.0, -2.5, 3.25, 0.0, 0.125, -1.0]
    with pytest.raises(ValueError):
        parse_wrench("1, 2, 3")


def test_faults_fire_once_and_are_checked() -> None:
    f = FaultPlan(drop_at=1.0, delay_at=2.0, delay=0.3)
    assert not f.due("drop_at", 0.9) and f.due("drop_at", 1.0) and not f.due("drop_at", 1.1)
    assert f.output_delay(1.9) == 0.0 and f.output_delay(2.0) == 0.3
    assert f.fired == {"drop_at": 1.0, "delay_at": 2.0}
    for bad in ({"drop_at": -1.0}, {"delay_at": 1.0}, {"delay": 100.0}):
        with pytest.raises(ValueError):
            FaultPlan(**bad)  # type: ignore[arg-type]


def test_only_loopback_addresses_are_served() -> None:
    assert check_host("127.0.3.4") == "127.0.3.4"
    for bad in ("192.168.1.10", "localhost", "::1"):
        with pytest.raises(ConfigError):
            check_host(bad)


@pytest.mark.parametrize(
    "args, words",
    [
        (["--host", "10.1.2.3"], "loopback"),
        (["--host", "127.0.9.40", "--hand", "bogus"], "--hand must be one of"),
        (["--host", "127.0.9.40", "--hand", "interaction"], "needs --demo"),
        (["--host", "127.0.9.40", "--delay-at", "1", "--delay", "0"], "--delay"),
        (["--host", "127.0.9.40", "--ft-rate", "900"], "--ft-rate"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(args: list[str], words: str) -> None:
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "posedyn_cli",
            "ursim",
            "--pipeline",
            "pipelines/realistic.toml",
            *args,
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and words in lines[0], res.stderr
    assert "Traceback" not in res.stderr


def test_a_clients_text_message_is_read_in_both_protocols() -> None:
    v2 = text_message("hello", source="client")
    kind, payload = PackageReader().feed(v2)[0]
    assert kind == Package.TEXT_MESSAGE
    assert parse_text_message(payload, 2) == "[client] hello"
    assert parse_text_message(b"\x01hi", 1) == "hi"

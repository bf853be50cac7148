"""The ``uavspoof`` help as a new user reads it, and what the command line prints when a path fails.

Every sub-command registered in this installation is walked: its help is plain text (no reST
markup), every option says what it does, and a default is printed once."""

import argparse
import errno
import subprocess
import sys
from pathlib import Path

import pytest

from uavspoof_env import registry
from uavspoof_env.cli.main import build_parser, main

ROOT = Path(__file__).resolve().parent.parent


def _sub_parsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


SUB = _sub_parsers()


def test_every_registered_command_is_walked():
    assert {"escape-time", "observation-table", *registry.command_names()} <= set(SUB)


def test_the_top_level_help_is_plain_text():
    text = build_parser().format_help()
    assert "`" not in text and ":mod:" not in text
    assert all(name in text for name in SUB)


@pytest.mark.parametrize("name", sorted(SUB))
def test_sub_command_help_is_plain_and_complete(name):
    parser = SUB[name]
    text = parser.format_help()
    assert "`" not in text and ":mod:" not in text and ":func:" not in text
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        assert action.help, f"uavspoof {name} {'/'.join(action.option_strings) or action.dest}: no help"
        shown = parser._get_formatter()._expand_help(action) if action.help else ""
        assert shown.count("(default:") <= 1 and shown.count("default") <= 1, f"uavspoof {name}: {shown!r}"
        if action.default is None or action.default is False:
            assert "(default: None)" not in shown and "(default: False)" not in shown


def test_python_dash_m_runs_the_command_line():
    res = subprocess.run([sys.executable, "-m", "uavspoof_env", "--help"], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0 and "escape-time" in res.stdout and "reproduce" in res.stdout


def test_the_observation_table_command_prints_every_field():
    from uavspoof_env.sim.observation import FIELDS

    res = subprocess.run(
        [sys.executable, "-W", "error::RuntimeWarning", "-m", "uavspoof_env", "observation-table", "--agents", "4"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert res.returncode == 0, res.stderr
    assert all(f"`{name}`" in res.stdout for name, _, _ in FIELDS)


@pytest.mark.parametrize("under", ["file", "file/sub"])
def test_an_out_folder_that_cannot_be_made_is_one_line(tmp_path, capsys, under):
    (tmp_path / "file").write_text("")
    out = tmp_path / under
    assert main(["reproduce", "--out", str(out), "--quick"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("uavspoof: error: ") and str(out) in err


def _failing(exc: OSError):
    def add(sub):
        p = sub.add_parser("failing", help="raise an OSError")
        p.add_argument("--out", default="somewhere", help="where it would write")

        def run(args):
            raise exc

        p.set_defaults(func=run)

    return add


def test_a_full_disk_names_the_out_folder(capsys):
    registry.register_command("failing", _failing(OSError(errno.ENOSPC, "No space left on device")))
    try:
        assert main(["failing", "--out", "results"]) == 1
    finally:
        registry.unregister_command("failing")
    assert capsys.readouterr().err == "uavspoof: error: writing under results: No space left on device\n"


def test_an_oserror_that_names_no_path_keeps_its_traceback():
    registry.register_command("failing", _failing(ConnectionRefusedError(errno.ECONNREFUSED, "Connection refused")))
    try:
        with pytest.raises(ConnectionRefusedError):
            main(["failing"])
    finally:
        registry.unregister_command("failing")

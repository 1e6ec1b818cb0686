"""A run's options are declared once (syndicate.options.RunOptions): the command line's
``demo`` and ``run`` take each field's flag, and what they parse is the field's value."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from syndicate.cli import build_parser
from syndicate.demo import run
from syndicate.launcher import PLACEMENTS
from syndicate.options import OptionError, RunOptions


def _parsed(*argv: str) -> RunOptions:
    return RunOptions.from_args(build_parser().parse_args(["demo", *argv]))


def test_the_command_line_is_the_options_and_its_defaults_theirs() -> None:
    assert _parsed() == RunOptions()
    flags = {f.metadata["flag"] for f in dataclasses.fields(RunOptions) if f.metadata["flag"]}
    demo = next(
        a for a in build_parser()._subparsers._group_actions[0].choices["demo"]._actions
        if a.dest == "placement"
    )  # fmt: skip
    assert demo.choices == PLACEMENTS and "--break" in flags


def test_each_option_parses_to_its_field() -> None:
    o = _parsed(
        "--placement", "one", "--seed", "4", "--break", "spar-carrier-1@60.5",
        "--host", "robots=ip netns exec ns-robots", "--real", "rib-catcher-1=realbot-1",
        "--real-frame", "1,2,90", "--no-check", "--record", "run.mcap", "--no-planner",
    )  # fmt: skip
    assert (o.placement, o.seed, o.check, o.planner) == ("one", 4, False, False)
    assert o.breakdowns == {"spar-carrier-1": 60.5}
    assert o.hosts == {"robots": ("ip", "netns", "exec", "ns-robots")}
    assert o.real == ("rib-catcher-1=realbot-1",) and o.real_frame == (1.0, 2.0, 90.0)
    assert o.record == str(Path("run.mcap").resolve())


def test_a_bad_option_is_refused_naming_it(capsys) -> None:
    with pytest.raises(OptionError, match="mode: 'fast' is not one of lockstep, realtime"):
        RunOptions(mode="fast")
    with pytest.raises(OptionError, match=r"--record: 'run.log' must end in \.mcap"):
        RunOptions(record="/tmp/run.log")
    assert run(placement="everywhere") == 2  # the library's call: exit 2, nothing started
    assert "placement: 'everywhere' is not one of" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        build_parser().parse_args(["demo", "--break", "spar-carrier-1"])
    assert "expected ROBOT@SECONDS" in capsys.readouterr().err

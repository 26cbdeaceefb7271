"""The CLI's surface is uniform: every option has help text (its default shown), numeric lists
are comma-separated everywhere, option names carry units one way, old spellings still parse."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys

import pytest

from replay.rerun_core import ReplayResult, exit_reason
from supervisor.cli import COMMANDS, HelpFormatter, Parser, build_parser


def subparsers(
    parser: argparse.ArgumentParser, prog: str
) -> list[tuple[str, argparse.ArgumentParser]]:
    out = [(prog, parser)]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out += subparsers(sub, f"{prog} {name}")
    return out


def every_parser() -> list[tuple[str, argparse.ArgumentParser]]:
    out = []
    for name in COMMANDS:
        parser, _ = build_parser([name])
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        out += subparsers(sub.choices[name], f"fleetsafe {name}")
    return out


PARSERS = every_parser()


@pytest.mark.parametrize(("prog", "parser"), PARSERS, ids=[p for p, _ in PARSERS])
def test_every_option_has_help_and_shows_its_default(
    prog: str, parser: argparse.ArgumentParser
) -> None:
    assert isinstance(parser, Parser) and parser.formatter_class is HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction | argparse._SubParsersAction):
            continue
        name = "/".join(action.option_strings) or action.dest
        assert action.help and len(action.help) > 8, f"{prog} {name}: no help text"
    text = parser.format_help()
    for action in parser._actions:
        d = action.default
        if action.option_strings and d not in (None, False, [], argparse.SUPPRESS):
            assert "default" in (action.help or "") or "(default: " in text, (prog, action.dest)


UNIT_SUFFIXES = ("-s", "-ms", "-hz", "-mps", "-rps", "-deg", "-n", "-m", "-kg", "-bytes")
TIME_WORDS = ("duration", "timeout", "ttl", "lease", "handoff", "period", "response-time", "age")


@pytest.mark.parametrize(("prog", "parser"), PARSERS, ids=[p for p, _ in PARSERS])
def test_quantities_carry_their_unit_in_the_name(
    prog: str, parser: argparse.ArgumentParser
) -> None:
    for action in parser._actions:
        longs = [o for o in action.option_strings if o.startswith("--")]
        if not longs or action.type is None:
            continue
        main = longs[0]  # the documented spelling; later ones are old spellings kept for scripts
        if any(w in main for w in TIME_WORDS) or main in ("--cruise-mps", "--tolerance-mps"):
            assert main.endswith(UNIT_SUFFIXES), f"{prog} {main}: no unit in the name"


def test_old_spellings_still_parse() -> None:
    parser, _ = build_parser(["demo"])
    args = parser.parse_args(["demo", "--duration", "3", "--cruise", "2"])
    assert (args.duration, args.cruise) == (3.0, 2.0)
    args = parser.parse_args(["demo", "--duration-s", "4", "--cruise-mps", "1.5"])
    assert (args.duration, args.cruise) == (4.0, 1.5)
    parser, _ = build_parser(["bench"])
    spaced = parser.parse_args(["bench", "core", "--drones", "1", "10", "--persons", "5"])
    commas = parser.parse_args(["bench", "core", "--drones", "1,10", "--persons", "5"])
    assert spaced.drones == commas.drones == [1, 10] and commas.persons == [5]


def test_numeric_lists_are_comma_separated_everywhere() -> None:
    for prog, parser in PARSERS:
        for action in parser._actions:
            if action.nargs in ("+", "*") and action.option_strings:
                assert "comma-separated" in (action.help or ""), f"{prog} {action.dest}"


def test_replay_says_why_it_exits_non_zero() -> None:
    assert exit_reason(ReplayResult(decisions=5)) == (0, "")
    code, why = exit_reason(ReplayResult())
    assert code == 3 and "no decisions" in why  # NO-EVIDENCE (issue 12)
    code, why = exit_reason(ReplayResult(decisions=5, n_diff=2))
    assert code == 1 and "2 of 5 decisions differ" in why
    code, why = exit_reason(ReplayResult(decisions=5, errors=["x"]))
    assert code == 2 and "cannot be replayed" in why


def test_help_formatter_keeps_percent_signs() -> None:
    p = Parser(prog="x")
    p.add_argument("--level", default="95%", help="a level")
    assert re.search(r"\(default: 95%\)", p.format_help())


def test_a_benchmark_imports_only_itself() -> None:
    """`fleetsafe bench e2e` builds its parser without importing every other benchmark (scipy,
    rerun and the trials pipeline took ~3 s), and still parses its own arguments."""
    code = (
        "import sys; from supervisor.cli import build_parser; "
        "argv = ['bench', 'e2e', '--drones', '10']; p, _ = build_parser(argv); "
        "a = p.parse_args(argv); "
        "m = sys.modules; "
        "print(a.drones, 'replay.bench_view' in m, 'profiles.trials.benchmark' in m)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["[10]", "False", "False"]

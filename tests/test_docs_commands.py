"""Every ``python tasks/...`` and ``python tools/...`` command line in README.md and docs/*.md parses.

Each command runs its script as ``__main__`` up to the point where the script's own parser (tyro
or argparse) has read the options, and stops there: the options' names, values and types are
checked by the code that would read them, and nothing is simulated. Commands are taken from
fenced and indented code blocks (with ``\\`` continuations) and from inline code; a shell chain
(``&&``, ``;``, a trailing ``&``) contributes its python part. Placeholders such as ``<policy>`` or ``$POLICY`` stay as
they are: they stand where a path goes, and a path is not opened while parsing.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import runpy
import shlex
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
COMMAND = re.compile(r"python3? (?:tasks|tools)/\w+\.py")

# Commands that are not one command line, each with the reason; a listed command that is no
# longer in the docs fails the test, so that this list stays true.
SKIPPED = {
    "python tasks/td2td.py collect|train|evaluate": "names three subcommands at once, as prose",
    "python tasks/plan.py once|evaluate|merge": "names three subcommands at once, as prose",
    # docs/RESULTS.md is kept by another owner; this line is a template, not a command.
    "python tasks/train.py --num-envs N --max-iterations 4 --ppo.save-interval 100 --run-dir /tmp/tpN":
        "RESULTS.md: N stands for each of the world counts the comment lists",
}  # fmt: skip


def doc_commands(path: Path) -> list[tuple[int, str]]:
    """(line number, command) of each tasks/tools command line in a Markdown file."""
    found, fenced, pending, start = [], False, "", 0
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        code = fenced or line.startswith("    ")
        if code and line.rstrip().endswith("\\"):
            start = start if pending else number
            pending += line.rstrip()[:-1] + " "
            continue
        if pending:
            line, number, pending = pending + line.strip(), start, ""
        for piece in [line] if code else re.findall(r"`([^`]+)`", line):
            for part in re.split(r"&&|;|&", piece):
                match = COMMAND.search(part)
                if match:
                    found.append((number, part[match.start() :].split(" #")[0].strip()))
    return found


ALL = [(f"{path.name}:{number}", command) for path in DOCS for number, command in doc_commands(path)]


class Parsed(BaseException):
    """Raised where the script's parser returns: the command line parsed. (Not an Exception, so
    that the scripts' own error handling lets it through.)"""

    def __init__(self, args):
        self.args_ = args


@contextlib.contextmanager
def stop_after_parsing():
    import tyro

    tyro_cli, parse_args = tyro.cli, argparse.ArgumentParser.parse_args
    inside_tyro = []

    def tyro_then_stop(*a, **kw):
        inside_tyro.append(True)
        try:
            result = tyro_cli(*a, **kw)
        finally:
            inside_tyro.pop()
        raise Parsed(result)

    def argparse_then_stop(self, args=None, namespace=None):
        result = parse_args(self, args, namespace)
        if inside_tyro:
            return result
        raise Parsed(result)

    tyro.cli, argparse.ArgumentParser.parse_args = tyro_then_stop, argparse_then_stop
    try:
        yield
    finally:
        tyro.cli, argparse.ArgumentParser.parse_args = tyro_cli, parse_args


def parse(command: str):
    """Run ``command``'s script until its options are parsed; return what its parser made."""
    words = shlex.split(command, comments=True)
    script = REPO / words[1]
    argv, stderr = sys.argv, io.StringIO()
    sys.argv = [str(script), *words[2:]]
    try:
        with stop_after_parsing(), contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
            runpy.run_path(str(script), run_name="__main__")
    except Parsed as done:
        return done.args_
    except SystemExit as exc:
        if exc.code in (0, None):  # --help
            return None
        pytest.fail(f"{command}\n  does not parse (exit {exc.code}):\n{stderr.getvalue()[-2000:]}")
    finally:
        sys.argv = argv
    pytest.fail(f"{command}\n  ran to the end without parsing options")


def test_the_docs_have_commands_and_the_skipped_ones_are_still_there():
    commands = {c for _, c in ALL}
    assert len(commands) > 40
    assert not set(SKIPPED) - commands, "SKIPPED lists commands the docs no longer have"
    scripts = {c.split()[1] for c in commands}
    assert {"tasks/train.py", "tasks/evaluate.py", "tools/sim2sim.py", "tools/export_usd.py"} <= scripts


@pytest.mark.parametrize(
    "command",
    [
        "python tools/sim2sim.py --policy p.pt --no-such-option",  # tyro
        "python tasks/evaluate.py --policy p.pt --experiments walk",  # tyro, a value outside its choices
        "python tools/timestep_study.py --newton-duration soon",  # tyro, a value of the wrong type
    ],
)
def test_a_command_that_does_not_parse_fails(command):
    with pytest.raises(pytest.fail.Exception, match="does not parse"):
        parse(command)


@pytest.mark.parametrize("where, command", [c for c in ALL if c[1] not in SKIPPED], ids=lambda x: x)
def test_doc_command_parses(where, command):
    args = parse(command)
    if args is not None and command.startswith("python tools/sim2sim.py"):
        # sim2sim reads its comma-separated lists after parsing; they are part of the command line.
        sim2sim = sys.modules.get("sim2sim_docs") or _load("sim2sim_docs", "tools/sim2sim.py")
        sim2sim.suite_cfg(args)
        sim2sim._sweeps(args.sweep)


def _load(name: str, path: str):
    from helpers import load_script

    return load_script(name, REPO / path)

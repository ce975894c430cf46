"""The command line's structure: every option documented, every handler reachable, small modules,
and no torch or Pyro where a command does not need them."""

import argparse
import ast
import json
import subprocess
import sys
from pathlib import Path

import ppl_publicself.cli as cli

CLI_DIR = Path(cli.__file__).parent


def _parsers(parser, path=("publicself",)):
    """``(path, parser)`` for the parser and every subparser under it, recursively."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, path + (name,))


def test_every_option_and_subcommand_has_help():
    missing = []
    for path, parser in _parsers(cli.build_parser()):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                missing += [f"{' '.join(path)} {c.dest}" for c in action._choices_actions if not c.help]
            elif not action.help or action.help == argparse.SUPPRESS:
                missing.append(f"{' '.join(path)} {'/'.join(action.option_strings) or action.dest}")
    assert not missing, f"without help: {missing}"


def test_every_command_runs_a_handler_the_package_exports():
    """``main`` looks a command's handler up by name on ``ppl_publicself.cli`` (where tests replace
    them), so each must be exported there, and each exported ``_cmd_*`` must belong to a command."""
    used = set()
    for path, parser in _parsers(cli.build_parser()):
        func = parser.get_default("func")
        if func is not None:
            assert getattr(cli, func.__name__, None) is func, (path, func.__name__)
            used.add(func.__name__)
    assert used == {n for n in dir(cli) if n.startswith("_cmd_")}


def test_model_flags_are_alike_in_every_command():
    """``--model``, ``--belief``, ``--likelihood`` and ``--rationality`` come from one helper: the same
    type, choices and (but for the default named) help wherever they appear."""
    seen, rationality = {}, set()
    for path, parser in _parsers(cli.build_parser()):
        for action in parser._actions:
            flag = next(iter(action.option_strings), None)
            if flag == "--rationality":
                rationality.add((action.type, action.default))
            if flag in ("--model", "--belief", "--likelihood"):
                i = action.help.rindex(action.default)
                words = action.help[:i] + "DEFAULT" + action.help[i + len(action.default):]
                shape = (action.type, tuple(action.choices or ()), words)
                seen.setdefault(flag, {})[" ".join(path)] = shape
    for flag, by_command in seen.items():
        assert len(set(by_command.values())) == 1, (flag, by_command)
    assert len(rationality) == 1, rationality
    assert set(seen["--model"]) == {"publicself infer", "publicself fit", "publicself synthetic-judgments"}


def test_modules_and_functions_stay_small():
    for f in sorted(CLI_DIR.glob("*.py")):
        text = f.read_text()
        assert len(text.splitlines()) <= 500, f.name
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                assert node.end_lineno - node.lineno + 1 <= 80, (f.name, node.name)


LAZY = """
import contextlib, io, json, sys
import ppl_publicself.cli as c

c.build_parser()
codes = []
for argv in (["--help"], ["infer", "--help"], ["plot", "--help"]):
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            c.main(argv)
        except SystemExit as e:
            codes.append(e.code)
with contextlib.redirect_stdout(io.StringIO()):
    codes.append(c.main(["plot", sys.argv[1], "--out", sys.argv[2]]))
print(json.dumps({"codes": codes, "torch": "torch" in sys.modules, "pyro": "pyro" in sys.modules}))
"""


def test_help_and_plot_import_neither_torch_nor_pyro(tmp_path):
    csv = tmp_path / "post.csv"
    csv.write_text("t,p_apple,p_pear,se\n0,0.5,0.5,\n1,0.7,0.3,0.01\n2,0.9,0.1,0.02\n")
    r = subprocess.run([sys.executable, "-c", LAZY, str(csv), str(tmp_path / "post.png")], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert res == {"codes": [0, 0, 0, 0], "torch": False, "pyro": False}
    assert (tmp_path / "post.png").read_bytes().startswith(b"\x89PNG")

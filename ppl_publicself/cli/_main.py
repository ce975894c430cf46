"""The ``publicself`` parser and :func:`main`: plugins first, then the command, and every failure
in one line with its exit code."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InputError
from . import experiment, inference, paper, policies, pragmatics, world
from ._args import ArgumentRefused, _argument_message, _Parser

#: the commands, in the order ``publicself --help`` lists them
COMMANDS = (world.add_scenario, world.add_simulate, world.add_render, policies.add_train, policies.add_evaluate,
            policies.add_import_policy, inference.add_infer, inference.add_fit, inference.add_plot,
            world.add_episodes, paper.add_reproduce, paper.add_study, paper.add_foodtrucks, experiment.add_compare,
            experiment.add_synthetic_judgments, pragmatics.add_interpret, paper.add_demo, experiment.add_experiment)


def build_parser() -> argparse.ArgumentParser:
    """The whole command line: the top-level flags and one subparser per command."""
    from .._version import __version__

    p = _Parser(prog="publicself", description="Bayesian theory of mind for RL agents: the PublicSelf model.")
    p.add_argument("--version", action="version", version=f"ppl-publicself {__version__}")
    p.add_argument("--plugin", action="append", default=[], metavar="FILE.py",
                   help="a Python file to run first, which may register perspectives, likelihoods and actor policies "
                        "(models.register_perspective, policies.register_likelihood, policies.register_actor_policy); "
                        "installed packages do so through entry points without it")
    sub = p.add_subparsers(dest="command", required=True)
    for add in COMMANDS:
        add(sub)
    return p


def _os_error_message(e: OSError) -> str:
    """One line for an OS failure: the path(s) and the system's words."""
    paths = [str(f) for f in (e.filename, e.filename2) if f is not None]
    words = e.strerror or str(e)
    return f"{' -> '.join(paths)}: {words}" if paths else words


def _say(message: str) -> None:
    """Print ``message`` as the last line on stderr: progress bars still open (a command stopped
    midway) are closed first, so they neither run into the message nor redraw after it."""
    tqdm = getattr(sys.modules.get("tqdm"), "tqdm", None)
    for bar in list(getattr(tqdm, "_instances", ())):
        try:
            bar.close()
        except Exception:  # a bar in a broken state must not hide the message
            pass
    print(message, file=sys.stderr)


def _plugins_first(argv) -> None:
    """Run the ``--plugin`` files before the command line is parsed, so that what they register
    is known to its checks (a malformed ``--plugin`` is left to the full parser to report)."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--plugin", action="append", default=[])
    try:
        known, _ = pre.parse_known_args(argv)
    except SystemExit:
        return
    for path in known.plugin:
        _load_plugin(path)


def _load_plugin(path: str) -> None:
    """Run a user's plugin file (it registers what it defines); its errors are the user's input."""
    import runpy

    p = Path(path)
    if p.suffix != ".py" or not p.is_file():
        raise InputError("--plugin", path, "a Python file (.py) that registers perspectives, likelihoods or policies")
    try:
        runpy.run_path(str(p), run_name=f"publicself_plugin_{p.stem}")
    except InputError as e:
        raise InputError("--plugin", path, f"it raised: {e}") from None
    except Exception as e:  # a user's file: any failure is reported in one line
        raise InputError("--plugin", path, f"running it failed: {type(e).__name__}: {e}") from None


def _run(args) -> int:
    """Run the parsed command's handler, looked up by name in ``ppl_publicself.cli`` at call time
    (so that one replaced there, by a test, is the one that runs)."""
    from .. import cli

    return getattr(cli, args.func.__name__, args.func)(args)


def main(argv: list[str] | None = None) -> int:
    """Run the ``publicself`` command line; returns the exit code.

    The one place where the outside world meets a command: a refused argument or input ends in one
    line and exit code 2, a failure of the system (a full disk, a file that vanished: ``OSError``)
    in one line naming the path and exit code 1, Ctrl-C in one line and exit code 130; never in a
    traceback."""
    command = "publicself"
    try:
        _plugins_first(sys.argv[1:] if argv is None else argv)
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except ArgumentRefused as e:
            print(f"{e.prog}: error: {_argument_message(e.message)} (see `{e.prog} --help`)", file=sys.stderr)
            return 2
        command = f"publicself {args.command}" + (f" {args.experiment_command}" if args.command == "experiment" else "")
        return _run(args)
    except InputError as e:
        _say(f"{command}: error: {e}")
        return 2
    except KeyboardInterrupt:
        _say(f"{command}: interrupted (no output file was left half-written)")
        return 130
    except MemoryError:
        _say(f"{command}: error: out of memory; use smaller settings (e.g. fewer --particles)")
        return 1
    except OSError as e:
        _say(f"{command}: error: {_os_error_message(e)}")
        return 1

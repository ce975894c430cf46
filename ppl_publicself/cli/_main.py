"""The ``publicself`` parser and :func:`main`: plugins first, then the command, and every failure
in one line with its exit code."""

from __future__ import annotations

import argparse
import atexit
import sys
from pathlib import Path

from ..errors import InputError
from . import experiment, inference, paper, policies, pragmatics, showing, world
from ._args import ArgumentRefused, _argument_message, _Parser

#: the commands, in the order ``publicself --help`` lists them
COMMANDS = (world.add_scenario, world.add_simulate, world.add_render, policies.add_train, policies.add_evaluate,
            policies.add_import_policy, inference.add_infer, inference.add_fit, inference.add_plot,
            world.add_episodes, paper.add_reproduce, paper.add_study, paper.add_foodtrucks, showing.add_showing,
            experiment.add_compare, experiment.add_synthetic_judgments, pragmatics.add_interpret, paper.add_demo,
            experiment.add_experiment)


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


#: the ``--plugin`` files run so far (real paths), to name one when an error comes from inside it
_PLUGIN_FILES: set[str] = set()
#: set (to anything but ``0`` or empty) to see the traceback of a plug-in's error instead of one line
TRACEBACK_ENV = "PUBLICSELF_TRACEBACK"


def _plugin_frame(e: BaseException) -> tuple[BaseException, str, int] | None:
    """The error, file and line of the innermost frame of a ``--plugin`` file in the traceback of
    ``e`` or of the errors it was raised from (Pyro re-raises a model's error as a new one)."""
    import os
    import traceback

    seen = set()
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        frames = [f for f in traceback.extract_tb(e.__traceback__) if os.path.realpath(f.filename) in _PLUGIN_FILES]
        if frames:
            return e, frames[-1].filename, frames[-1].lineno
        e = e.__cause__ or e.__context__
    return None


def _plugin_message(e: BaseException) -> str | None:
    """One line for an error raised inside a plug-in (``None`` if it did not come from one)."""
    import os

    found = _plugin_frame(e)
    if found is None or os.environ.get(TRACEBACK_ENV, "") not in ("", "0"):
        return None
    err, file, line = found
    words = (str(err).strip().splitlines() or [""])[0]
    what = f"{type(err).__name__}: {words}" if words else type(err).__name__
    if isinstance(err, SystemExit):
        what = f"it called sys.exit({err.code!r}); a plug-in registers what it defines and does not end the command"
    return f"the plug-in {file}, line {line}: {what} (set {TRACEBACK_ENV}=1 for the traceback)"


def _load_plugin(path: str) -> None:
    """Run a user's plugin file (it registers what it defines); its errors are the user's input."""
    import os
    import runpy

    p = Path(path)
    if p.suffix != ".py" or not p.is_file():
        raise InputError("--plugin", path, "a Python file (.py) that registers perspectives, likelihoods or policies")
    _PLUGIN_FILES.add(os.path.realpath(p))
    try:
        runpy.run_path(str(p), run_name=f"publicself_plugin_{p.stem}")
    except InputError as e:
        raise InputError("--plugin", path, f"it raised: {e}") from None
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # a user's file: any failure (sys.exit too) is reported in one line
        if os.environ.get(TRACEBACK_ENV, "") not in ("", "0"):
            raise
        found = _plugin_frame(e)
        line = f", line {found[2]}" if found else ""
        what = (f"it called sys.exit({e.code!r}); a plug-in registers what it defines and does not end the command"
                if isinstance(e, SystemExit) else f"running it failed{line}: {type(e).__name__}{f': {e}' if str(e) else ''}")
        raise InputError("--plugin", path, what) from None


def _run(args) -> int:
    """Run the parsed command's handler, looked up by name in ``ppl_publicself.cli`` at call time
    (so that one replaced there, by a test, is the one that runs)."""
    from .. import cli

    return getattr(cli, args.func.__name__, args.func)(args)


#: set once the program's command is over (see :func:`_late_interrupts`)
_FINISHED: list[str] = []


def _quiet_finalization() -> None:
    """The last exit handler (registered first): past it the interpreter answers SIGINT with the
    default action, death with no line, so a finished command ignores it from here on."""
    import signal

    if _FINISHED:
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        except ValueError:
            pass


atexit.register(_quiet_finalization)


def _late_interrupts(command: str) -> None:
    """From here on (the command is over: its output complete, its line printed) Ctrl-C ends the
    process at once with one line and exit code 130, instead of a traceback from an exit handler
    (torch's) or a silent death by the signal; after the last exit handler it is ignored."""
    import os
    import signal

    def stop(signum, frame):
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # a closed or broken stream must not keep the line back
                pass
        os.write(2, f"{command}: interrupted after it had finished (its output is complete)\n".encode())
        os._exit(130)

    try:
        signal.signal(signal.SIGINT, stop)
    except ValueError:  # not the main thread
        return
    _FINISHED.append(command)


def main(argv: list[str] | None = None) -> int:
    """Run the ``publicself`` command line; returns the exit code.

    The one place where the outside world meets a command: a refused argument or input ends in one
    line and exit code 2, a failure of the system (a full disk, a file that vanished: ``OSError``)
    in one line naming the path and exit code 1, Ctrl-C in one line and exit code 130; never in a
    traceback. An error raised inside a ``--plugin`` file (its factory, ``act``, likelihood; a
    ``sys.exit`` or another ``BaseException`` too) is the user's input: one line naming the file and
    the line, exit code 2, and the traceback only with ``PUBLICSELF_TRACEBACK=1``."""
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
    except InputError as e:  # the error as raised, not Pyro's copy of it with the trace's shapes appended
        _say(f"{command}: error: " + " ".join(str(e.original()).splitlines()))
        return 2
    except KeyboardInterrupt:
        _say(f"{command}: interrupted (no output file was left half-written)")
        return 130
    except MemoryError:
        _say(f"{command}: error: out of memory; use smaller settings (e.g. fewer --particles)")
        return 1
    except OSError as e:
        if (message := _plugin_message(e)) is not None:
            _say(f"{command}: error: {message}")
            return 2
        _say(f"{command}: error: {_os_error_message(e)}")
        return 1
    except BaseException as e:  # a plug-in's own error (its factory, act, likelihood), sys.exit included
        if (message := _plugin_message(e)) is None:
            raise
        _say(f"{command}: error: {message}")
        return 2
    finally:
        if argv is None:  # the program itself (not a test calling main): its last moments too
            try:
                _late_interrupts(command)
            except KeyboardInterrupt:  # Ctrl-C while the handler was being put in place
                _say(f"{command}: interrupted after it had finished (its output is complete)")
                raise SystemExit(130) from None

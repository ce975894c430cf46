"""What every ``publicself`` command shares: the bounds of its arguments, the ``type=`` checks that
enforce them, the parser that reports a refusal in one line, and the model flags.

Only the standard library is imported here: building the parser (``publicself --help``) must not
load torch or Pyro.
"""

from __future__ import annotations

import argparse
import math

#: bounds of the command-line arguments, checked before any work (exit code 2 outside them)
SEED_MAX = 2**32 - 1  # numpy's seeds are 0 <= seed < 2**32
MAX_PARTICLES = 10_000_000  # SIS particles: a documented ceiling (1e9 ended in an allocator error), not a measured limit
MAX_STEPS = 100_000  # simulate --max-steps: every step is kept in the episode file
MAX_TRAIN_STEPS = 10**10
MAX_ENVS = 1024  # train --envs (ppl_publicself.policies.training.MAX_ENVS)
MAX_THREADS = 1024
MAX_EPISODES = 10_000_000  # evaluate --episodes
MAX_PER_TYPE = 10_000  # study --per-type (ppl_publicself.paper.observer_study.MAX_PER_TYPE)
FPS_RANGE = (0.1, 100.0)  # render --fps: a GIF stores frame times in 1/100 s up to 655 s
MAX_RATIONALITY = 1000.0


def whole_number(lo: int, hi: int, what: str):
    """An argparse ``type=``: a whole number ``lo <= n <= hi``, else a message naming the value and the range."""
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"= {text!r}: not a whole number; use {what} from {lo:,} to {hi:,}") from None
        if not lo <= n <= hi:
            raise argparse.ArgumentTypeError(f"= {text!r}: out of range; use {what} from {lo:,} to {hi:,}")
        return n

    parse.__name__ = "whole number"
    return parse


def finite_number(lo: float, hi: float, what: str, *, above: bool = False):
    """An argparse ``type=``: a finite number in ``[lo, hi]`` (``(lo, hi]`` with ``above``); NaN and
    infinities are refused."""
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"= {text!r}: not a number; use {what}") from None
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"= {text!r}: not a finite number; use {what}")
        if not (lo < x <= hi if above else lo <= x <= hi):
            raise argparse.ArgumentTypeError(f"= {text!r}: out of range; use {what}")
        return x

    parse.__name__ = "number"
    return parse


SEED = whole_number(0, SEED_MAX, "a seed")
PARTICLES = whole_number(1, MAX_PARTICLES, "a number of particles")
RATIONALITY = finite_number(0.0, MAX_RATIONALITY, f"a number from 0 to {MAX_RATIONALITY:g}")
PROBABILITY = finite_number(0.0, 1.0, "a probability")


def perspective_name(text: str) -> str:
    """An argparse ``type=``: a built-in, registered (``--plugin``) or installed perspective."""
    from ..models.evidence import perspective_names

    names = perspective_names()
    if text not in names:
        raise argparse.ArgumentTypeError(f"= {text!r}: unknown perspective; use one of {', '.join(names)} "
                                         "(or register one in a file given with --plugin)")
    return text


class ArgumentRefused(Exception):
    """argparse refused the command line; ``prog`` is the (sub)command and ``message`` argparse's words."""

    def __init__(self, prog: str, message: str):
        super().__init__(message)
        self.prog, self.message = prog, message


class _Parser(argparse.ArgumentParser):
    """argparse, but a refused command line raises :class:`ArgumentRefused` (main prints one line)."""

    def error(self, message: str):
        raise ArgumentRefused(self.prog, message)

    def _get_values(self, action, arg_strings):
        """argparse drops a value ``--`` (``--seed=--``) and then passes an empty list on,
        unchecked; refuse it like any other bad value."""
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            raise argparse.ArgumentError(action, "= '--': expected a value")
        return super()._get_values(action, arg_strings)


def _argument_message(message: str) -> str:
    """argparse's ``argument --seed: = '-1': ...`` as ``--seed = '-1': ...`` (one line)."""
    if message.startswith("argument "):
        flag, _, rest = message[len("argument "):].partition(": ")
        message = f"{flag} {rest}" if rest.startswith("= ") else f"{flag}: {rest}"
    return " ".join(message.split())


def add_model_flags(p: argparse.ArgumentParser, *, model: str | None = None, belief: str | None = None,
                    likelihood: str | None = "pi_meta",
                    rationality: str | None = "the actor's rationality: how strongly it prefers the better actions "
                                              "(default 1)",
                    settings: bool = False, particles: int | None = None, particles_help: str | None = None) -> None:
    """The flags that choose and set up a model, the same in every command that takes them.

    ``model``, ``belief``, ``likelihood`` and ``particles`` are the command's defaults, and
    ``rationality`` the help of ``--rationality`` (default 1); ``None`` leaves that flag out.
    ``settings`` adds ``--p-detect``, ``--q-away`` and ``--prior-apple``."""
    if model is not None:
        p.add_argument("--model", default=model, type=perspective_name,
                       help=f"the perspective: privateself, btom, publicself, or a registered one (see --plugin); "
                            f"default {model}")
    if belief is not None:
        p.add_argument("--belief", choices=["deterministic", "probabilistic"], default=belief,
                       help="how the observer tracks what the actor has seen: deterministic (a fruit in the actor's "
                            "view is seen) or probabilistic (it may be missed, and fruits found out of sight); "
                            f"default {belief}")
    if likelihood is not None:
        p.add_argument("--likelihood", default=likelihood,
                       help="the actor's action probabilities: pi_meta, heuristic, a pi_meta checkpoint (.pt), or a "
                            f"registered likelihood (see --plugin); default {likelihood}")
    if rationality is not None:
        p.add_argument("--rationality", type=RATIONALITY, default=1.0, help=rationality)
    if settings:
        p.add_argument("--p-detect", type=PROBABILITY, default=0.8,
                       help="probabilistic beliefs: the chance that the actor notices a fruit in its view "
                            "(default 0.8)")
        p.add_argument("--q-away", type=PROBABILITY, default=0.5,
                       help="probabilistic beliefs: the chance that the actor found a fruit while out of the "
                            "observer's sight (default 0.5)")
        p.add_argument("--prior-apple", type=finite_number(0.0, 1.0, "a probability from 0 to 1"), default=0.5,
                       help="the prior probability that the actor wants an apple (default 0.5)")
    if particles is not None:
        p.add_argument("--particles", type=PARTICLES, default=particles,
                       help=particles_help or f"SIS particles for probabilistic beliefs (default {particles})")


def add_cluster_flags(p: argparse.ArgumentParser) -> None:
    """``--workers N`` (a local Dask cluster of N processes) and ``--scheduler ADDRESS`` (an existing
    cluster), exclusive; neither: one process, as before (:mod:`ppl_publicself.parallel`)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=whole_number(1, 256, "a number of worker processes"), default=None,
                   help="spread the tasks over a local Dask cluster of this many processes (one thread each); the "
                        "results are the same bytes whatever the count (default: this process alone)")
    g.add_argument("--scheduler", type=_scheduler, default=None, metavar="ADDRESS",
                   help="run the tasks on an existing Dask cluster: its scheduler's address (tcp://host:8786) or "
                        "scheduler file; its workers need this package installed (docs/scale.md)")


def _scheduler(text: str) -> str:
    """An argparse ``type=``: a scheduler address or an existing scheduler file."""
    from ..errors import InputError
    from ..parallel import check_cluster

    try:
        return check_cluster(None, text)[1]
    except InputError as e:
        raise argparse.ArgumentTypeError(f"= {text!r}: {e.hint}") from None


_scheduler.__name__ = "scheduler address"

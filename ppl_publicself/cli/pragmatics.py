"""The pragmatics command: ``interpret``."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..output import check_writable
from ._args import MAX_STEPS, PROBABILITY, SEED, add_model_flags, whole_number


def add_interpret(sub) -> None:
    s = sub.add_parser("interpret", help="interpret what the observer says through the intention it attributes "
                                         "(iota2), under trust and distrust, and whether to act on it",
                       description="Interpret an utterance said at step --step of an episode (paper sections 2.1 and "
                                   "2.2): its meaning under trust (formula 5) and distrust (formula 6) from PublicSelf's "
                                   "iota2, and whether to act on it, comparing iota2 with the actor's own intention "
                                   "iota0. See ppl_publicself/pragmatics for the literal meanings and the speaker.")
    s.add_argument("episode", help="an episode file, figure1 (the paper's figure 1), or a shipped episode's name")
    s.add_argument("--step", type=whole_number(0, MAX_STEPS, "a step"), default=None,
                   help="the step at which it is said (a posterior row: after action --step; default the last)")
    s.add_argument("--utterance", required=True,
                   help='"you can get this" (this), "no, the other one" (other) or "not that one" (not-that)')
    s.add_argument("--referents", nargs="+", required=True, metavar="REF",
                   help="apple or pear (objects the observer holds) or fruit indices it sees; for other and "
                        "not-that, that one (the object the actor heads for) first")
    s.add_argument("--iota0", default="target",
                   help="the actor's own intention: target (the episode's target; default), privateself, or P(apple)")
    add_model_flags(s, belief="deterministic", likelihood="pi_meta", particles=1000)
    s.add_argument("--seed", type=SEED, default=0, help="seed of SIS (probabilistic beliefs)")
    s.add_argument("--noise", type=PROBABILITY, default=0.05,
                   help="the speaker's chance of saying any alternative at random (default 0.05)")
    s.add_argument("--threshold", type=PROBABILITY, default=0.5,
                   help="act on the utterance when P(agree) exceeds this (default 0.5)")
    s.add_argument("--json", action="store_true", help="print one JSON object instead of the text report")
    s.add_argument("--out", help="also write the JSON record to this file")
    s.set_defaults(func=_cmd_interpret)


def _interpret_episode(text: str):
    """An episode file, a shipped episode's name, or ``figure1`` (the paper's figure 1)."""
    from ..paper.episodes import SHIPPED, shipped_episode
    from ..paper.figure1 import walk_away
    from ..world import Episode

    if Path(text).is_file():
        return Episode.load(text)
    if text in SHIPPED:
        return shipped_episode(text)
    if text == "figure1":
        return walk_away()
    raise InputError("episode", text, f"an episode file, figure1, or a shipped episode ({', '.join(SHIPPED)})")


def _iota0(text: str):
    """``--iota0``: a source the pragmatics know (``target``, ``privateself``), or P(apple) as a number."""
    from .. import pragmatics

    if text in pragmatics.IOTA0_SOURCES:
        return text
    try:
        return float(text)
    except ValueError:
        raise InputError("--iota0", text, "target (the episode's target), privateself, or P(apple) as a "
                         "number in [0, 1]") from None


def _cmd_interpret(args) -> int:
    from ..output import json_text

    from .. import inference, models, pragmatics

    if args.out:
        check_writable(args.out, "--out")
    ep = _interpret_episode(args.episode)
    step = len(ep) - 1 if args.step is None else args.step
    iota0 = _iota0(args.iota0)
    spec = models.make("publicself", belief=args.belief, likelihood=args.likelihood, rationality=args.rationality)
    engine = (inference.Enumeration(seed=args.seed) if args.belief == "deterministic"
              else inference.SIS(particles=args.particles, seed=args.seed))
    names = {"step": "--step", "utterance": "--utterance", "referents": "--referents", "iota0": "--iota0"}
    try:
        res = pragmatics.interpret(ep, step, args.utterance, args.referents, model=spec, engine=engine, iota0=iota0,
                                   noise=args.noise, threshold=args.threshold)
    except InputError as e:
        head = (e.field or "").split("[")[0]
        if head in names:
            raise InputError(names[head] + (e.field or "")[len(head):], e.value, e.hint) from None
        raise
    if args.out:
        from ..output import write_json

        write_json(args.out, res.to_dict())
    if args.json:
        print(json_text(res.to_dict()))
    else:
        print(res.report())
        if args.out:
            print(f"wrote {args.out}")
    return 0

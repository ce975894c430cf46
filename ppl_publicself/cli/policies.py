"""The policies' commands: ``train``, ``evaluate`` and ``import-policy``."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError
from ..output import check_writable
from ._args import MAX_ENVS, MAX_EPISODES, MAX_THREADS, MAX_TRAIN_STEPS, SEED, whole_number

TARGETS = ["apple", "pear"]


# ---------------------------------------------------------------------- train
def add_train(sub) -> None:
    s = sub.add_parser("train", help="train pi_meta (meta) or an actor policy (actor) with PPO")
    s.add_argument("role", choices=["meta", "actor"],
                   help="meta: pi_meta, on belief features phi; actor: an actor policy, on image strips")
    s.add_argument("--intention", choices=TARGETS, default="apple", help="the actor's target (actor only)")
    s.add_argument("--steps", type=whole_number(1, MAX_TRAIN_STEPS, "a number of environment steps"), default=1_000_000,
                   help="environment steps to train for (default 1,000,000)")
    s.add_argument("--seed", type=SEED, default=0, help="seed of the training run")
    s.add_argument("--envs", type=whole_number(1, MAX_ENVS, "a number of parallel environments"), default=8,
                   help="parallel environments (default 8)")
    s.add_argument("--threads", type=whole_number(1, MAX_THREADS, "a number of torch threads"), default=1,
                   help="torch threads (default 1)")
    s.add_argument("--out", required=True, help="checkpoint .pt to write (a .curve.png goes next to it)")
    s.set_defaults(func=_cmd_train)


def _cmd_train(args) -> int:
    import torch

    check_writable(args.out, "--out")  # before the training, not after it
    check_writable(Path(args.out).with_suffix(".curve.png"), "--out (its .curve.png)")
    from ..policies.training import train

    if args.threads:
        torch.set_num_threads(args.threads)
    cmd = "publicself train " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["train"] else None
    summary = train(args.role, intention=args.intention, steps=args.steps, seed=args.seed, out=args.out,
                    n_envs=args.envs, command=cmd)
    print(f"wrote {summary['checkpoint']} and {summary['curve']}: {summary['steps']} steps in "
          f"{summary['wall_time_s']:.0f} s, success rate over the last 200 training episodes "
          f"{summary['final_success_rate']:.2f}")
    return 0


# ---------------------------------------------------------------------- evaluate
def add_evaluate(sub) -> None:
    s = sub.add_parser("evaluate", help="success, wrong-fruit and timeout rates of a policy on random scenarios")
    s.add_argument("policy", help="pi_meta, pi_a, pi_p, heuristic, random, a .pt checkpoint, or a "
                                  "stable-baselines3 .zip model (trusted files only)")
    s.add_argument("--intention", choices=TARGETS, help="target (default: the policy's own, apple for pi_meta)")
    s.add_argument("--episodes", type=whole_number(1, MAX_EPISODES, "a number of episodes"), default=500,
                   help="random scenarios to run (default 500)")
    s.add_argument("--seed", type=SEED, default=0, help="seed of the random scenarios and of the policy")
    s.add_argument("--json", action="store_true", help="print only one JSON object")
    s.set_defaults(func=_cmd_evaluate)


def _cmd_evaluate(args) -> int:
    from ..output import json_text

    from ..policies.actors import default_target, load_actor
    from ..policies.evaluate import evaluate

    if args.policy == "pi_meta" or args.policy == "heuristic":
        target = args.intention or "apple"
    else:
        target = args.intention or default_target(args.policy)
    policy = load_actor(args.policy, target=target)
    res = evaluate(policy, episodes=args.episodes, seed=args.seed, target=target, progress=not args.json)
    if args.json:
        print(json_text({k: res[k] for k in ("success_rate", "wrong_rate", "timeout_rate", "median_steps")}))
    else:
        print(f"{args.policy} (target {target}), {res['episodes']} random scenarios from seed {args.seed}")
        print(f"  success rate   {res['success_rate']:.3f}   ({target} touched first)")
        print(f"  wrong rate     {res['wrong_rate']:.3f}   (the other kind touched first)")
        print(f"  timeout rate   {res['timeout_rate']:.3f}   (no fruit within the step limit)")
        print(f"  median steps   {res['median_steps']:.1f}   (to the target, successful episodes)")
    return 0


# ---------------------------------------------------------------------- import-policy
def add_import_policy(sub) -> None:
    s = sub.add_parser("import-policy", help="convert a stable-baselines3 PPO/A2C MlpPolicy .zip to a .pt checkpoint",
                       description="Convert a stable-baselines3 model trained on this package's environment "
                                   "(PPO or A2C, MlpPolicy with tanh layers: their default) to the package's "
                                   "plain-torch checkpoint. A .zip is trusted code: loading it unpickles objects.")
    s.add_argument("model", help="the stable-baselines3 .zip (written by model.save)")
    s.add_argument("--out", required=True, help="checkpoint .pt to write")
    s.add_argument("--role", choices=["actor", "meta"],
                   help="actor (image strips) or meta (belief features phi); default: what the model's "
                        "observation space says (checked)")
    s.add_argument("--intention", choices=TARGETS,
                   help="actor only: the target it was trained for (default apple; a .zip does not record it)")
    s.set_defaults(func=_cmd_import_policy)


def _cmd_import_policy(args) -> int:
    check_writable(args.out, "--out")
    if not str(args.out).endswith(".pt"):
        raise InputError("--out", args.out, "write a .pt checkpoint (the suffix by which --policy and --likelihood "
                         "recognise one)")
    from ..policies.sb3 import import_sb3_policy

    cmd = "publicself import-policy " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["import-policy"] else None
    res = import_sb3_policy(args.model, args.out, role=args.role, intention=args.intention, command=cmd)
    strips = f"{res['frame_stack']} stacked image strips" if res["frame_stack"] > 1 else "the image strip"
    what = ("pi_meta-style policy on belief features phi" if res["role"] == "meta" else
            f"actor policy for {res['intention']} on {strips}")
    print(f"wrote {args.out}: {what}, hidden layers {res['hidden']}, from {res['algorithm']} {args.model} "
          f"({res['steps']} steps, seed {res['seed']}); action probabilities agree with the model's to "
          f"{res['max_abs_diff']:.1e} on 512 observations")
    return 0

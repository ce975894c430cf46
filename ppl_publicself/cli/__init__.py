"""The ``publicself`` command line.

::

    publicself scenario --seed 3 --out scenario.json
    publicself simulate --seed 3 --policy random --out episode.json
    publicself simulate --scenario scenario.json --policy random --seed 0 --out episode.json
    publicself simulate --scenario edited.json --actions episode.json --out counterfactual.json
    publicself simulate --seed 3 --policy model.zip --out episode.json     # a stable-baselines3 model
    publicself import-policy model.zip --out policy.pt
    publicself render episode.json --out episode.gif
    publicself demo --out demo_out
    publicself experiment build --out site                 # the paper's human study (section 5)
    publicself experiment serve site --db study.sqlite --port 8000
    publicself experiment export --db study.sqlite --out judgments.csv
    publicself synthetic-judgments --model btom --rationality 2 --participants 20 --seed 0 --out synthetic.csv
    publicself compare synthetic.csv --out comparison --fit
    publicself interpret figure1 --step 8 --utterance "you can get this" --referents apple pear

One module per group of commands, each holding its subparsers beside their handlers: ``world``
(scenario, simulate, render, episodes), ``policies`` (train, evaluate, import-policy),
``inference`` (infer, fit, plot), ``paper`` (reproduce, study, foodtrucks, demo), ``experiment``
(experiment build/serve/export, compare, synthetic-judgments), ``pragmatics`` (interpret) and ``showing`` (showing);
``_args`` has what they share, ``_main`` the parser and :func:`main`. Nothing here imports torch
or Pyro: each handler imports what it needs when it runs, so ``publicself --help`` is quick.

The handlers (``_cmd_*``) and :func:`render_episode` are looked up here when they run, so that a
test may replace them on this module.
"""

from __future__ import annotations

from ._args import (FPS_RANGE, MAX_ENVS, MAX_EPISODES, MAX_PARTICLES, MAX_PER_TYPE, MAX_RATIONALITY, MAX_STEPS,
                    MAX_THREADS, MAX_TRAIN_STEPS, PARTICLES, SEED, SEED_MAX, ArgumentRefused, add_model_flags,
                    finite_number, perspective_name, whole_number)
from ._main import build_parser, main
from .experiment import (_cmd_compare, _cmd_experiment_build, _cmd_experiment_export, _cmd_experiment_import,
                         _cmd_experiment_serve, _cmd_synthetic_judgments)
from .inference import _cmd_fit, _cmd_infer, _cmd_plot
from .paper import DEMO_FILES, REPRODUCTION_PARTICLES, _cmd_demo, _cmd_foodtrucks, _cmd_reproduce, _cmd_study
from .policies import _cmd_evaluate, _cmd_import_policy, _cmd_train
from .pragmatics import _cmd_interpret
from .showing import _cmd_showing
from .world import _cmd_episodes, _cmd_render, _cmd_scenario, _cmd_simulate, render_episode

__all__ = ["main", "build_parser"]

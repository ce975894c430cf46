"""Bringing your own perspective, likelihood and actor policy: a perspective built from a few
choices (here an observer who sees a wider area), registered from a user's file or an installed
entry point, seen by ``publicself infer --model``, and held to the built-ins' invariance tests."""

import textwrap

import numpy as np
import pytest

from ppl_publicself import ObserverArea, inference, models, replay
from ppl_publicself.cli import main
from ppl_publicself.errors import InputError
from ppl_publicself.models import evidence as evidence_module
from ppl_publicself.paper.episodes import episodes_dir, shipped_episode
from ppl_publicself.policies import base as policy_base
from ppl_publicself.policies import likelihood as likelihood_module

from _episodes import LIK, observed_episodes

WIDE = models.Perspective(actor="in_area", fruits="in_area", cone="assumed", area=ObserverArea(cols=(4, 20)),
                          description="an observer who sees columns 4 to 20")

PLUGIN = textwrap.dedent("""
    from ppl_publicself import ObserverArea, models
    from ppl_publicself.policies import HeuristicLikelihood, register_likelihood
    models.register_perspective("wide_btom", models.Perspective(
        actor="in_area", fruits="in_area", cone="assumed", area=ObserverArea(cols=(4, 20))))
    register_likelihood("greedy_heuristic", lambda: HeuristicLikelihood(8.0))
""")


@pytest.fixture
def registered():
    """Registrations made by a test are removed after it."""
    before = (dict(evidence_module._REGISTERED), dict(likelihood_module._LIKELIHOODS), dict(policy_base._REGISTRY))
    yield
    for reg, old in zip((evidence_module._REGISTERED, likelihood_module._LIKELIHOODS, policy_base._REGISTRY), before):
        reg.clear()
        reg.update(old)


def test_the_built_ins_are_such_choices_bit_for_bit(registered):
    """A perspective registered with the built-in choices gives the built-in's posterior, bit for
    bit, in both belief modes (the builder is the one mechanism behind all three)."""
    ep = observed_episodes("full")[0]
    for name, choices in (("privateself", dict(actor="always", fruits="all", cone="true")),
                          ("btom", dict(actor="in_area", fruits="in_area", cone="assumed")),
                          ("publicself", dict(actor="in_area", fruits="own_view", cone="assumed"))):
        models.register_perspective(f"my_{name}", models.Perspective(**choices))
        for belief, engine in (("deterministic", inference.Enumeration()),
                               ("probabilistic", inference.SIS(exact_states=0, particles=300, max_particles=300, seed=2))):
            a = inference.infer(ep, models.make(name, belief=belief, likelihood=LIK), engine)
            b = inference.infer(ep, models.make(f"my_{name}", belief=belief, likelihood=LIK), engine)
            np.testing.assert_array_equal(a.p_intention, b.p_intention)
            np.testing.assert_array_equal(a.mc_se, b.mc_se)


def test_a_wider_observer_sees_more(registered):
    """The wide observer witnesses every step the episode's observer does and more, knows more
    fruits from the start, and its posterior differs from BToM's."""
    models.register_perspective("wide_btom", WIDE)
    ep = shipped_episode("blind_pi_a")
    narrow = models.build_evidence(ep, "btom")
    wide = models.build_evidence(ep, "wide_btom")
    assert bool((wide.witnessed >= narrow.witnessed).all()) and int(wide.witnessed.sum()) > int(narrow.witnessed.sum())
    assert int(wide.revealed.sum()) >= int(narrow.revealed.sum())
    a = inference.infer(ep, models.make("btom"), inference.Enumeration())
    b = inference.infer(ep, models.make("wide_btom"), inference.Enumeration())
    assert np.abs(a.p_apple - b.p_apple).max() > 0.01


def _causal():
    """The built-ins' truncation check (tests/inference/test_causal.py), loaded from its file."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("_causal", Path(__file__).parents[1] / "inference" / "test_causal.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("fov", [None, 180.0], ids=["equal_cone", "wide_cone"])
def test_a_registered_perspective_passes_the_causality_tests(registered, fov):
    """Truncation invariance, as for the built-ins: exact to 1e-9 and SIS bit for bit, both
    belief modes, equal and wider assumed cones, on the shipped episodes."""
    causal = _causal()
    models.register_perspective("wide_btom", WIDE)
    checked = 0
    for i, name in enumerate(causal.SHIPPED):
        ep = causal._with_cone(shipped_episode(name), fov)
        for belief in causal.BELIEFS:
            for engine_name in causal.ENGINES:
                checked += causal._check(ep, "wide_btom", belief, engine_name, causal._cuts(ep, 1, i), "pi_meta")
    assert checked > 0


def test_a_registered_perspective_swaps_apples_and_pears(registered):
    """Swapping the kinds swaps the posterior (an identity of the construction, as for the built-ins)."""
    models.register_perspective("wide_btom", WIDE)
    ep = observed_episodes("full")[1]
    sw = replay(ep.scenario.swapped(), ep.actions, ep.config, target=ep.target)
    spec = models.make("wide_btom", likelihood=LIK)
    a = inference.infer(ep, spec, inference.Enumeration())
    b = inference.infer(sw, spec, inference.Enumeration())
    np.testing.assert_allclose(a.p_apple, b.p_pear, atol=1e-12)


def test_a_plugin_file_registers_what_the_cli_then_takes(tmp_path, capsys, registered):
    plugin = tmp_path / "my_models.py"
    plugin.write_text(PLUGIN)
    src = str(episodes_dir() / "blind_pi_a.json")
    out = tmp_path / "wide.csv"
    rc = main(["--plugin", str(plugin), "infer", src, "--model", "wide_btom", "--likelihood", "greedy_heuristic",
               "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert out.exists() and "wide_btom" in capsys.readouterr().out
    rc = main(["infer", src, "--model", "no_such_model", "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert rc == 2 and "--model = 'no_such_model'" in err and "wide_btom" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "bad.py"
    bad.write_text("raise RuntimeError('oops')\n")
    rc = main(["--plugin", str(bad), "infer", src, "--out", str(tmp_path / "y.csv")])
    err = capsys.readouterr().err
    assert rc == 2 and "--plugin" in err and "RuntimeError: oops" in err and not (tmp_path / "y.csv").exists()


def test_installed_entry_points_are_found(tmp_path, monkeypatch, registered):
    """A package that declares entry points (``ppl_publicself.perspectives``, ``.likelihoods``,
    ``.policies``) is found without any flag: here a dist-info folder on ``sys.path``."""
    pkg = tmp_path / "mypkg.py"
    pkg.write_text(textwrap.dedent("""
        from ppl_publicself import ObserverArea, models
        from ppl_publicself.policies import HeuristicLikelihood, RandomPolicy
        WIDE = models.Perspective(actor="in_area", fruits="in_area", cone="assumed", area=ObserverArea(cols=(2, 22)))
        def soft():
            return HeuristicLikelihood(0.5)
        def lazy(target=None, config=None):
            return RandomPolicy()
    """))
    dist = tmp_path / "mypkg-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mypkg\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(textwrap.dedent("""
        [ppl_publicself.perspectives]
        ep_wide = mypkg:WIDE
        [ppl_publicself.likelihoods]
        ep_soft = mypkg:soft
        [ppl_publicself.policies]
        ep_lazy = mypkg:lazy
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "ep_wide" in models.perspective_names()
    from ppl_publicself.policies import actor_policy_names, get_actor_policy, get_likelihood, likelihood_names

    assert "ep_soft" in likelihood_names() and "ep_lazy" in actor_policy_names()
    ep = shipped_episode("simple_pi_a")
    post = inference.infer(ep, models.make("ep_wide", likelihood="ep_soft"), inference.Enumeration())
    assert np.isfinite(post.p_apple).all()
    assert get_likelihood("ep_soft").beta == 0.5 and get_actor_policy("ep_lazy").name == "random"


def test_bad_perspectives_are_refused():
    for kwargs, field in ((dict(actor="sometimes"), "actor"), (dict(fruits="some"), "fruits"), (dict(cone="wide"), "cone"),
                          (dict(area=(4, 20)), "area"), (dict(actor="always", fruits="own_view"), "fruits")):
        with pytest.raises(InputError, match=f"^{field} = "):
            models.Perspective(**kwargs)
    for name in ("btom", "not a name", 3):
        with pytest.raises(InputError, match="^name = "):
            models.register_perspective(name, WIDE)
    with pytest.raises(InputError, match="^perspective = "):
        models.make("no_such_perspective")


# ---------------------------------------------------------------------- issue 24: plug-ins that fail at run time
BROKEN_PLUGINS = {
    "factory": ("""
        from ppl_publicself.policies import register_actor_policy
        def factory(target=None, config=None):
            raise RuntimeError("factory broke")
        register_actor_policy("broken", factory)
     """, "simulate", 3, "RuntimeError: factory broke"),
    "act": ("""
        from ppl_publicself.policies import RandomPolicy, register_actor_policy
        class Bad(RandomPolicy):
            def act(self, observation, info):
                raise ValueError("act broke")
        register_actor_policy("broken", lambda target=None, config=None: Bad())
     """, "simulate", 4, "ValueError: act broke"),
    "act-base-exception": ("""
        from ppl_publicself.policies import RandomPolicy, register_actor_policy
        class Odd(BaseException):
            pass
        class Bad(RandomPolicy):
            def act(self, observation, info):
                raise Odd("not an Exception")
        register_actor_policy("broken", lambda target=None, config=None: Bad())
     """, "simulate", 6, "Odd: not an Exception"),
    "act-generator-exit": ("""
        from ppl_publicself.policies import RandomPolicy, register_actor_policy
        class Bad(RandomPolicy):
            def act(self, observation, info):
                raise GeneratorExit
        register_actor_policy("broken", lambda target=None, config=None: Bad())
     """, "simulate", 4, "GeneratorExit"),
    "act-sys-exit": ("""
        import sys
        from ppl_publicself.policies import RandomPolicy, register_actor_policy
        class Bad(RandomPolicy):
            def act(self, observation, info):
                sys.exit(0)
        register_actor_policy("broken", lambda target=None, config=None: Bad())
     """, "simulate", 5, "sys.exit(0)"),
    "likelihood": ("""
        from ppl_publicself.policies import HeuristicLikelihood, register_likelihood
        class Bad(HeuristicLikelihood):
            def __call__(self, features, rationality=1.0):
                raise ZeroDivisionError("likelihood broke")
        register_likelihood("broken", lambda: Bad())
     """, "infer", 4, "ZeroDivisionError: likelihood broke"),
    "likelihood-factory": ("""
        from ppl_publicself.policies import register_likelihood
        def factory():
            return 1 / 0
        register_likelihood("broken", factory)
     """, "infer", 3, "ZeroDivisionError"),
}


@pytest.mark.parametrize("kind", list(BROKEN_PLUGINS))
def test_a_plugin_failing_at_run_time_is_one_line_naming_its_file_and_line(tmp_path, capsys, registered, monkeypatch,
                                                                         kind):
    from ppl_publicself.cli import _main

    monkeypatch.delenv(_main.TRACEBACK_ENV, raising=False)
    text, command, line, words = BROKEN_PLUGINS[kind]
    plugin = tmp_path / "mine.py"
    plugin.write_text(textwrap.dedent(text).lstrip("\n"))
    out = tmp_path / "out.json"
    src = str(episodes_dir() / "simple_pi_a.json")
    argv = {"simulate": ["simulate", "--policy", "broken", "--seed", "0", "--out", str(out)],
            "infer": ["infer", src, "--likelihood", "broken", "--out", str(out)]}[command]
    rc = main(["--plugin", str(plugin), *argv])
    err = capsys.readouterr().err.split("\r")[-1]  # after the progress bar, closed before the message
    assert rc == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert f"{plugin}, line {line}" in err and words in err, err
    assert not out.exists()


def test_a_plugin_error_shows_its_traceback_under_the_flag(tmp_path, registered, monkeypatch):
    from ppl_publicself.cli import _main

    monkeypatch.setenv(_main.TRACEBACK_ENV, "1")
    plugin = tmp_path / "mine.py"
    plugin.write_text(textwrap.dedent(BROKEN_PLUGINS["act"][0]).lstrip("\n"))
    with pytest.raises(ValueError, match="act broke"):
        main(["--plugin", str(plugin), "simulate", "--policy", "broken", "--seed", "0", "--out", str(tmp_path / "o.json")])


@pytest.mark.parametrize("code", ["sys.exit(0)", "sys.exit(3)", "raise SystemExit", "raise GeneratorExit"])
def test_a_plugin_ending_the_process_while_it_loads_is_refused(tmp_path, capsys, registered, code):
    """Issue 24: ``sys.exit(0)`` in a plug-in ended the command silently with exit code 0."""
    plugin = tmp_path / "mine.py"
    plugin.write_text(f"import sys\n{code}\n")
    out = tmp_path / "out.json"
    rc = main(["--plugin", str(plugin), "simulate", "--seed", "0", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "--plugin" in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()

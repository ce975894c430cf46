"""Bring your own agent: stable-baselines3 models trained on the package's environment, used with
``--policy model.zip`` and converted with ``publicself import-policy``."""

import gymnasium as gym
import pandas as pd
import pytest
import torch

from ppl_publicself import ENV_ID, Episode, WorldConfig
from ppl_publicself.cli import main
from ppl_publicself.policies import CheckpointError, SB3Actor, load_actor, load_checkpoint, load_sb3_model
from ppl_publicself.policies.training import MetaFeatureWrapper
from ppl_publicself.world.env import FruitFieldEnv


@pytest.fixture(scope="module", autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def ppo(env, steps=256, **kwargs):
    """A tiny seeded PPO, trained as a README reader would train one."""
    from stable_baselines3 import PPO

    return PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=2, seed=0, device="cpu", **kwargs).learn(steps)


@pytest.fixture(scope="module")
def ppo_zip(tmp_path_factory):
    path = tmp_path_factory.mktemp("sb3") / "model.zip"
    ppo(gym.make(ENV_ID, target="apple")).save(path)
    return path


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_simulate_with_an_sb3_model_and_infer_on_its_episode(ppo_zip, tmp_path):
    ep_path, again = tmp_path / "ep.json", tmp_path / "again.json"
    assert main(["simulate", "--policy", str(ppo_zip), "--seed", "3", "--out", str(ep_path)]) == 0
    ep = Episode.load(ep_path)  # valid against the schema, and its actions replay to its poses
    assert ep.policy == "model" and ep.seed == 3 and ep.target == "apple" and len(ep) >= 1
    assert len(set(ep.actions)) > 1  # sampled from the model's distribution, not a constant
    assert main(["simulate", "--policy", str(ppo_zip), "--seed", "3", "--out", str(again)]) == 0
    assert Episode.load(again).actions == ep.actions  # fixed by the seed
    post = tmp_path / "post.csv"
    assert main(["infer", str(ep_path), "--out", str(post)]) == 0
    df = pd.read_csv(post)
    assert len(df) >= len(ep) and ((df.p_apple + df.p_pear - 1).abs() < 1e-6).all()
    actor = load_actor(str(ppo_zip))
    assert isinstance(actor, SB3Actor) and actor.role == "actor" and actor.sb3.algorithm == "PPO"


def test_a_cartpole_model_is_refused_naming_the_spaces(tmp_path, capsys):
    cartpole = tmp_path / "cartpole.zip"
    ppo(gym.make("CartPole-v1"), steps=64).save(cartpole)
    out = tmp_path / "ep.json"
    assert main(["simulate", "--policy", str(cartpole), "--seed", "3", "--out", str(out)]) == 2
    err = one_line_error(capsys)
    assert err.startswith(f"publicself simulate: error: {cartpole}: observation_space = 'Box([-4.8 -inf")
    assert "(4,), float32)': not this package's environment; expected Box(0.0, 1.0, (256,), float32)" in err
    assert "or Box(-inf, inf, (30,), float32)" in err and "its action_space Discrete(2) is not Discrete(5)" in err
    assert main(["import-policy", str(cartpole), "--out", str(tmp_path / "p.pt")]) == 2
    assert "observation_space = 'Box([-4.8" in one_line_error(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cartpole.zip"]  # nothing written
    with pytest.raises(CheckpointError, match=r"observation_space = 'Box\(\[-4\.8") as e:
        load_sb3_model(cartpole)
    assert e.value.field == "observation_space"


def make_venv(kind):
    """The vectorised environment of each kind of model: image strips, 4 stacked strips, belief features."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

    if kind == "image":
        return DummyVecEnv([lambda: FruitFieldEnv(target="apple")])
    if kind == "stacked":
        return VecFrameStack(DummyVecEnv([lambda: FruitFieldEnv(target="pear")]), 4)
    return DummyVecEnv([lambda: MetaFeatureWrapper(FruitFieldEnv(target="pear"))])


@pytest.mark.parametrize("kind", ["image", "stacked", "meta"])
def test_import_policy_gives_the_models_action_probabilities(kind, ppo_zip, tmp_path, capsys):
    path = ppo_zip
    if kind == "stacked":
        path = tmp_path / "stacked.zip"
        ppo(make_venv(kind), steps=128).save(path)
    elif kind == "meta":
        path = tmp_path / "meta.zip"
        ppo(make_venv(kind), steps=128).save(path)
    from stable_baselines3 import PPO

    model = PPO.load(path, device="cpu")
    pt = tmp_path / "policy.pt"
    intention = [] if kind == "meta" else ["--intention", "pear" if kind == "stacked" else "apple"]
    assert main(["import-policy", str(path), "--out", str(pt), *intention]) == 0
    assert "action probabilities agree with the model's" in capsys.readouterr().out
    net = load_checkpoint(pt)
    role, frames = {"image": ("actor", 1), "stacked": ("actor", 4), "meta": ("meta", 1)}[kind]
    assert (net.meta["role"], net.meta["frame_stack"], net.obs_dim) == (role, frames, 30 if role == "meta" else 256 * frames)
    assert net.meta["intention"] == {"image": "apple", "stacked": "pear", "meta": None}[kind]
    assert net.meta["world"] == WorldConfig().to_dict()
    tr = net.meta["training"]
    assert tr["algorithm"] == "PPO (stable-baselines3)" and tr["steps"] == model.num_timesteps and tr["seed"] == 0
    assert tr["imported_from"] == path.name and len(tr["sha256"]) == 64

    # observations of the model's own environment (frames stacked as it stacks them), and random ones
    venv = make_venv(kind)
    venv.seed(0)
    o, obs = venv.reset(), []
    for i in range(300):
        obs.append(torch.as_tensor(o))
        o, *_ = venv.step([i % 5])
    x = torch.cat(obs)
    x = torch.cat([x, torch.rand(256, x.shape[1]) if role == "actor" else torch.randn(256, x.shape[1])])
    with torch.no_grad():
        want = model.policy.get_distribution(x).distribution.probs
    got = net.log_probs(x).exp()
    assert (want - got).abs().max() < 1e-6

    # the checkpoint acts as the model does: the same seeded episode
    target = ["--target", "pear"] if kind != "image" else []
    ep_zip, ep_pt = tmp_path / "zip.json", tmp_path / "pt.json"
    assert main(["simulate", "--policy", str(path), "--seed", "5", *target, "--out", str(ep_zip)]) == 0
    assert main(["simulate", "--policy", str(pt), "--seed", "5", *target, "--out", str(ep_pt)]) == 0
    assert Episode.load(ep_zip).actions == Episode.load(ep_pt).actions


def test_import_policy_refuses_what_a_policy_net_cannot_hold(ppo_zip, tmp_path, capsys):
    from stable_baselines3 import DQN, PPO

    env = FruitFieldEnv()
    relu, dqn, pt = tmp_path / "relu.zip", tmp_path / "dqn.zip", tmp_path / "p.pt"
    PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0, device="cpu",
        policy_kwargs=dict(activation_fn=torch.nn.ReLU)).save(relu)
    DQN("MlpPolicy", env, buffer_size=100, seed=0, device="cpu").save(dqn)
    cases = [(relu, [], "activation_fn = 'ReLU': PolicyNet has tanh layers"),
             (dqn, [], "policy_class = 'DQNPolicy': only an actor-critic MlpPolicy (PPO, A2C) converts"),
             (ppo_zip, ["--role", "meta"], "role = 'meta': the model reads Box(0.0, 1.0, (256,), float32)")]
    for path, extra, words in cases:
        assert main(["import-policy", str(path), "--out", str(pt), *extra]) == 2
        assert words in one_line_error(capsys)
    assert not pt.exists()
    # a DQN or a ReLU PPO cannot be converted but acts through its .zip (greedily)
    for model in (dqn, relu):
        ep = tmp_path / f"{model.stem}.json"
        assert main(["simulate", "--policy", str(model), "--seed", "1", "--max-steps", "20", "--out", str(ep)]) == 0
        assert Episode.load(ep).policy == model.stem  # named after its file


def test_a_non_zip_or_truncated_model_gets_one_line(ppo_zip, tmp_path, capsys):
    text = tmp_path / "notes.zip"
    text.write_text("not a model at all\n")
    truncated = tmp_path / "truncated.zip"
    data = ppo_zip.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    missing = tmp_path / "missing.zip"
    out, pt = tmp_path / "ep.json", tmp_path / "p.pt"
    for path, words in [(text, "not a readable zip archive (BadZipFile: File is not a zip file)"),
                        (truncated, "truncated"), (missing, "no such file")]:
        for argv in (["simulate", "--policy", str(path), "--seed", "3", "--out", str(out)],
                     ["import-policy", str(path), "--out", str(pt)]):
            assert main(argv) == 2
            err = one_line_error(capsys)
            assert f"{path}: model = '{path}'" in err and words in err
            assert "stable-baselines3 model written by model.save('model.zip')" in err
    assert not out.exists() and not pt.exists()


@pytest.fixture(scope="module")
def nan_zip(ppo_zip, tmp_path_factory):
    """The tiny PPO with one NaN in its action head (as a diverged training leaves it)."""
    from stable_baselines3 import PPO

    model = PPO.load(ppo_zip, device="cpu")
    with torch.no_grad():
        model.policy.action_net.weight[0, 0] = float("nan")
    path = tmp_path_factory.mktemp("sb3nan") / "nan.zip"
    model.save(path)
    return path


@pytest.mark.parametrize("command", ["import-policy", "simulate", "evaluate"])
def test_a_model_with_nan_weights_is_refused_in_one_line(nan_zip, tmp_path, capsys, command):
    """Issue 24: these were tracebacks (NaN probabilities deep in the sampler)."""
    out = tmp_path / ("p.pt" if command == "import-policy" else "ep.json")
    argv = {"import-policy": ["import-policy", str(nan_zip), "--out", str(out)],
            "simulate": ["simulate", "--policy", str(nan_zip), "--seed", "0", "--out", str(out)],
            "evaluate": ["evaluate", str(nan_zip), "--episodes", "2"]}[command]
    assert main(argv) == 2
    err = one_line_error(capsys)
    assert "NaN or infinite" in err and "action_net.weight" in err and "nan.zip" in err, err
    assert not out.exists()

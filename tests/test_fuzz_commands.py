"""A seeded fuzz of the newer commands with corrupted inputs (issue 24): compare, synthetic-judgments,
interpret, fit, experiment build/serve/export, import-policy, plug-ins, and foodtrucks (with
corrupted copies of the Baker et al. files, where they are).

Every input is bad *by construction* (the generator keeps only variants that a strict parser
refuses, or that break a documented invariant), so every run must exit 2 with one line on
stderr and no traceback, write nothing, and any JSON the package writes must parse strictly.
Runs are in-process (``main``), each bounded by an alarm.
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import re
import shutil
import signal
import sqlite3
import textwrap
from pathlib import Path

import pytest

from ppl_publicself.cli import main
from ppl_publicself.paper.episodes import episodes_dir

EPISODE = episodes_dir() / "simple_pi_a.json"
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "baker2017"
BAKER = Path(os.environ.get("BAKER2017_DATA", SHARED))
RUN_LIMIT_S = 120  # no single run may take longer


class _Alarm(BaseException):
    pass


def _strict(text: str):
    def refuse(name):
        raise ValueError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def _parses(raw: bytes) -> bool:
    try:
        _strict(raw.decode("utf-8"))
        return True
    except (ValueError, UnicodeDecodeError, RecursionError):
        return False


@contextlib.contextmanager
def _bounded(seconds: int):
    def ring(*_):
        raise _Alarm()

    old = signal.signal(signal.SIGALRM, ring)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _refused(capsys, argv, out: Path | None = None) -> str:
    """Run ``main(argv)``: it must exit 2 with one line (no traceback) and leave ``out`` unwritten."""
    with _bounded(RUN_LIMIT_S):
        try:
            rc = main([str(a) for a in argv])
        except _Alarm:
            pytest.fail(f"ran past {RUN_LIMIT_S} s: {argv}")
    err = capsys.readouterr().err.split("\r")[-1]  # after a progress bar, closed before the message
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert rc == 2 and "Traceback" not in err and len(lines) == 1, (argv, rc, err[-2000:])
    if out is not None:
        assert not out.exists(), (argv, "wrote", out)
    return lines[0]


# ---------------------------------------------------------------------- bad JSON, bad CSV, by construction
_NUMBER = re.compile(rb"(?<![\w.\"])-?\d+(\.\d+)?([eE][-+]?\d+)?(?![\w.\"])")


def bad_json(rng: random.Random, good: bytes) -> bytes:
    """A variant of the JSON object ``good`` that no loader may take: not UTF-8, not strict JSON,
    not an object, or a number that is not finite (``1e999``) or has more digits than Python reads."""
    while True:
        how = rng.randrange(7)
        if how == 0:
            b = good[: rng.randrange(len(good))]
        elif how == 1:
            i = rng.randrange(len(good))
            return good[:i] + bytes([rng.choice([0x80, 0xC0, 0xFF, 0xFE])]) + good[i:]
        elif how == 2:
            b = bytearray(good)
            for _ in range(rng.randint(1, 5)):
                b[rng.randrange(len(b))] = rng.choice(b'[]{}:,"\\')
            b = bytes(b)
        elif how == 3:
            d = rng.randint(1, 5000)
            return b"[" * d + good + b"]" * d
        elif how in (4, 5):
            nums = list(_NUMBER.finditer(good))
            m = rng.choice(nums)
            new = rng.choice([b"NaN", b"Infinity", b"-Infinity"]) if how == 4 else \
                rng.choice([b"1e999", b"-1e999", b"9" * rng.randint(4400, 6000)])
            return good[:m.start()] + new + good[m.end():]
        else:
            b = bytes(rng.randrange(256) for _ in range(rng.randint(0, 300)))
        if not _parses(b) or not isinstance(_maybe(b), dict):
            return b


def _maybe(b: bytes):
    try:
        return _strict(b.decode("utf-8"))
    except (ValueError, UnicodeDecodeError, RecursionError):
        return None


JUDGMENT_HEADER = "participant,episode,step,p_apple"


def bad_judgments(rng: random.Random) -> bytes:
    """A judgments CSV that breaks one invariant ``compare`` relies on."""
    rows = [[f"p{p}", "simple_pi_a", str(t), f"{0.5 + 0.04 * t * (-1) ** p:.2f}"] for p in range(3) for t in range(11)]
    header = JUDGMENT_HEADER.split(",")
    how = rng.randrange(9)
    r = rng.randrange(len(rows))
    if how == 0:
        rows[r][3] = rng.choice(["1.5", "-0.01", "nan", "inf", "-inf", "abc", "", "50", "1e999", "0x1"])
    elif how == 1:
        rows[r][2] = rng.choice(["-1", "11", "1.5", "x", "", "1e3", "99999999999999999999999"])
    elif how == 2:
        rows[r][1] = rng.choice(["simple_pi_z", "", "SIMPLE_PI_A", "simple_pi_a ", "../simple_pi_a"])
    elif how == 3:
        rows[r][0] = rng.choice(["", " "])
    elif how == 4:
        header.pop(rng.randrange(4))
        rows = [row[:3] for row in rows]
    elif how == 5:
        rows.append(list(rows[r]))
        rows[-1][3] = "0.99" if rows[r][3] != "0.99" else "0.01"  # the same trial with another answer
    elif how == 6:
        rows = []
    elif how == 7:
        text = (",".join(header) + "\n" + "\n".join(",".join(x) for x in rows) + "\n").encode()
        i = rng.randrange(len(text))
        return text[:i] + bytes([rng.choice([0x80, 0xFF, 0xC0])]) + text[i:]
    else:
        return bytes(rng.randrange(256) for _ in range(rng.randint(0, 400)))
    return (",".join(header) + "\n" + "".join(",".join(x) + "\n" for x in rows)).encode()


# ---------------------------------------------------------------------- the fuzz
@pytest.fixture(scope="module")
def site(tmp_path_factory):
    from ppl_publicself.study import build_site

    out = tmp_path_factory.mktemp("fz") / "site"
    build_site(out)
    return out


@pytest.fixture(scope="module")
def sb3_zip(tmp_path_factory):
    sb3 = pytest.importorskip("stable_baselines3")
    from ppl_publicself.world.env import FruitFieldEnv

    path = tmp_path_factory.mktemp("sb3") / "ppo.zip"
    sb3.PPO("MlpPolicy", FruitFieldEnv(), n_steps=64, batch_size=64, seed=0, device="cpu").save(path)
    return path.read_bytes()


def test_corrupted_inputs_to_the_newer_commands_are_refused_in_one_line(tmp_path, capsys, site, sb3_zip):
    """300 generated cases: 80 judgment files to compare, 40 episodes to interpret, 30 to experiment
    build, 20 to synthetic-judgments, 20 to fit, 40 manifests to experiment serve, up to 30 databases
    to experiment export (damaged ones that SQLite's integrity check passes are left to the
    tampered-database fuzz), 20 models to import-policy, 20 plug-ins."""
    rng = random.Random(2424)
    good = EPISODE.read_bytes()
    counts = {}

    def case(name, argv, out=None):
        _refused(capsys, argv, out)
        counts[name] = counts.get(name, 0) + 1
        if out is not None and out.exists():
            shutil.rmtree(out) if out.is_dir() else out.unlink()

    j = tmp_path / "j.csv"
    for _ in range(80):
        j.write_bytes(bad_judgments(rng))
        case("compare", ["compare", j, "--models", "publicself/deterministic", "--bootstrap", "10", "--out",
                         tmp_path / "cmp"], tmp_path / "cmp")
    e = tmp_path / "e.json"
    for _ in range(40):
        e.write_bytes(bad_json(rng, good))
        case("interpret", ["interpret", e, "--utterance", "this", "--referents", "apple", "--likelihood", "heuristic",
                           "--out", tmp_path / "i.json"], tmp_path / "i.json")
    for _ in range(30):
        e.write_bytes(bad_json(rng, good))
        case("experiment build", ["experiment", "build", "--episodes", e, "--no-shipped", "--out", tmp_path / "site"],
             tmp_path / "site")
    for _ in range(20):
        e.write_bytes(bad_json(rng, good))
        case("synthetic-judgments", ["synthetic-judgments", "--episodes", e, "--only-given", "--participants", "2",
                                     "--likelihood", "heuristic", "--out", tmp_path / "s.csv"], tmp_path / "s.csv")
    for _ in range(20):
        e.write_bytes(bad_json(rng, good))
        case("fit", ["fit", e, "--model", "privateself", "--belief", "deterministic", "--out", tmp_path / "f.json"],
             tmp_path / "f.json")
    manifest = (site / "manifest.json").read_bytes()
    for i in range(40):
        s = tmp_path / f"site{i}"
        shutil.copytree(site, s)
        (s / "manifest.json").write_bytes(bad_json(rng, manifest))
        case("experiment serve", ["experiment", "serve", s, "--db", tmp_path / f"db{i}.sqlite", "--port", "0"])
        shutil.rmtree(s)
    db = tmp_path / "good.sqlite"
    from ppl_publicself.study import TrialStore, validate_trials

    with TrialStore(db) as store:
        store.add(validate_trials([{"participant": "p1", "episode": "simple_pi_a", "step": t, "p_apple": 0.5,
                                    "rt_ms": 900.0} for t in range(11)], {"simple_pi_a": 11}))
    raw_db = db.read_bytes()
    i = 0
    while counts.get("experiment export", 0) < 30:  # damage that misses the structure is drawn again
        i += 1
        assert i < 500, "no damaging corruption drawn"
        bad = tmp_path / f"bad{i}.sqlite"
        how = i % 3
        if how == 0:  # bytes damaged past the header
            b = bytearray(raw_db)
            for _ in range(rng.randint(20, 200)):
                b[rng.randrange(100, len(b))] = rng.randrange(256)
            bad.write_bytes(bytes(b))
            # damage may miss the structure (a changed value is the tampered-database fuzz of
            # tests/study/test_server.py): keep only what SQLite itself finds broken
            try:
                with contextlib.closing(sqlite3.connect(bad)) as c:
                    if c.execute("PRAGMA integrity_check").fetchone()[0] == "ok":
                        continue
            except (sqlite3.DatabaseError, UnicodeDecodeError):
                pass
        elif how == 1:
            bad.write_bytes(raw_db[: rng.randrange(1, 4096)])
        else:
            bad.write_bytes(bytes(rng.randrange(256) for _ in range(rng.randint(0, 5000))))
        case("experiment export", ["experiment", "export", "--db", bad, "--out", tmp_path / "x.csv"],
             tmp_path / "x.csv")
    z = tmp_path / "m.zip"
    for i in range(20):
        b = bytearray(sb3_zip)
        for _ in range(rng.randint(1, 40)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        if i % 4 == 0:
            b = b[: rng.randrange(len(b))]
        z.write_bytes(bytes(b))
        case("import-policy", ["import-policy", z, "--out", tmp_path / "m.pt"], tmp_path / "m.pt")
    for _ in range(20):
        where = rng.choice(["load", "factory", "act", "likelihood"])
        exc = rng.choice(["RuntimeError('x')", "KeyError('x')", "ZeroDivisionError", "RecursionError",
                          "Odd('not an Exception')", "GeneratorExit", "SystemExit(0)", "SystemExit(3)",
                          "TypeError(object())", "ValueError('\\u00e9' * 10000)"])
        plugin = tmp_path / "mine.py"
        plugin.write_text(_plugin(where, exc))
        out = tmp_path / "o.json"
        argv = ["simulate", "--policy", "broken", "--seed", "0", "--out", out] if where in ("load", "factory", "act") \
            else ["infer", EPISODE, "--likelihood", "broken", "--out", out]
        from ppl_publicself.models import evidence as evidence_module
        from ppl_publicself.policies import base as policy_base
        from ppl_publicself.policies import likelihood as likelihood_module

        regs = (evidence_module._REGISTERED, likelihood_module._LIKELIHOODS, policy_base._REGISTRY)
        before = [dict(r) for r in regs]
        try:
            case("plug-ins", ["--plugin", plugin, *argv], out)
        finally:
            for reg, old in zip(regs, before):
                reg.clear()
                reg.update(old)
    print("generated cases:", counts)
    assert sum(counts.values()) >= 300, counts
    assert list((tmp_path).glob(".*partial*")) == []


def _plugin(where: str, exc: str) -> str:
    head = "import sys\nfrom ppl_publicself.policies import HeuristicLikelihood, RandomPolicy, " \
           "register_actor_policy, register_likelihood\nclass Odd(BaseException):\n    pass\n"
    body = {
        "load": f"raise {exc}\n",
        "factory": f"def factory(target=None, config=None):\n    raise {exc}\nregister_actor_policy('broken', factory)\n",
        "act": (f"class Bad(RandomPolicy):\n    def act(self, observation, info):\n        raise {exc}\n"
                "register_actor_policy('broken', lambda target=None, config=None: Bad())\n"),
        "likelihood": (f"class Bad(HeuristicLikelihood):\n    def __call__(self, features, rationality=1.0):\n"
                       f"        raise {exc}\nregister_likelihood('broken', lambda: Bad())\n"),
    }[where]
    return head + textwrap.dedent(body)


def test_corrupted_copies_of_the_baker_files_are_refused_in_one_line(tmp_path, capsys, monkeypatch):
    """48 corrupted copies of the Baker et al. (2017) files: each refused in one line before the
    sweep (the sweep is replaced by a tripwire), or read whole when the damage missed every value."""
    if not (BAKER / "human_data.mat").exists():
        pytest.skip(f"needs the Baker et al. (2017) files in {BAKER} (git clone https://github.com/clbaker/BToM "
                    "and set BAKER2017_DATA to its data folder)")
    from ppl_publicself.worlds.foodtrucks import paper

    class Reached(Exception):
        pass

    def tripwire(*a, **k):
        raise Reached()

    monkeypatch.setattr(paper, "predict_all", tripwire)
    rng = random.Random(5)
    data = tmp_path / "baker"
    shutil.copytree(BAKER, data)
    names = sorted(p.name for p in BAKER.glob("*.mat"))
    refused = loaded = 0
    for i in range(48):
        n = names[i % len(names)]
        g = (BAKER / n).read_bytes()
        b = bytearray(g)
        how = rng.randrange(4)
        if how == 0:
            b = b[: rng.randrange(len(b))]
        elif how == 1:
            for _ in range(rng.randint(1, 30)):
                b[rng.randrange(len(b))] = rng.randrange(256)
        elif how == 2:
            for _ in range(rng.randint(1, 5)):
                b[rng.randrange(128, min(len(b), 400))] = rng.randrange(256)
        else:
            b = b[:128] + bytes(rng.randrange(256) for _ in range(rng.randrange(1, 2000)))
        (data / n).write_bytes(bytes(b))
        out = tmp_path / "ft"
        try:
            with _bounded(RUN_LIMIT_S):
                rc = main(["foodtrucks", "--data", str(data), "--out", str(out), "--splits", "2"])
        except Reached:
            loaded += 1  # the damage missed every value the package reads (it reads them whole)
        else:
            err = capsys.readouterr().err
            assert rc == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, (n, how, err[-2000:])
            assert not out.exists()
            refused += 1
        capsys.readouterr()
        (data / n).write_bytes(g)
    assert refused + loaded == 48 and refused >= 24, (refused, loaded)

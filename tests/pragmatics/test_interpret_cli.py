"""`publicself interpret`: the figure-1 case from the command line, JSON output, refused input."""

import json

import pytest

from ppl_publicself.cli import main
from ppl_publicself.paper.figure1 import walk_away

FIG1 = ["interpret", "figure1", "--step", "8", "--utterance", "Hey, you can get this", "--referents", "apple", "pear"]


def test_figure1_from_the_command_line(capsys, tmp_path):
    assert main(FIG1) == 0
    out = capsys.readouterr().out
    trust = next(line for line in out.splitlines() if line.startswith("trust"))
    distrust = next(line for line in out.splitlines() if line.startswith("distrust"))
    assert "act on it" in trust and "do not act on it" not in trust
    assert "do not act on it" in distrust

    assert main(FIG1 + ["--json", "--out", str(tmp_path / "fig1.json")]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d == json.loads((tmp_path / "fig1.json").read_text())
    assert d["trust"]["p_interpretation"]["pear (held)"] > 0.9
    assert d["distrust"]["p_interpretation"]["pear (held)"] < 0.1
    assert d["trust"]["act"] is True and d["distrust"]["act"] is False
    assert d["iota0_source"] == "the episode's target, pear" and d["meta"]["model"] == "publicself"


def test_mistaken_reading_from_an_episode_file(capsys, tmp_path):
    path = tmp_path / "apple.json"
    walk_away(target="apple").save(path)
    assert main(["interpret", str(path), "--step", "8", "--utterance", "this", "--referents", "apple", "pear",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["trust"]["p_interpretation"]["pear (held)"] > 0.9 and d["trust"]["act"] is False


@pytest.mark.parametrize("words, refs", [("no, the other one", ["2", "0"]), ("Not that one.", ["0", "1", "2"])])
def test_negative_utterances_on_a_shipped_episode(capsys, words, refs):
    assert main(["interpret", "misleading_pi_a", "--step", "7", "--utterance", words, "--referents", *refs,
                 "--iota0", "privateself", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert abs(sum(d["trust"]["p_interpretation"].values()) - 1) < 1e-12
    assert d["utterance"]["referents"][0] == f"fruit {refs[0]} ({'pear' if refs[0] == '2' else 'apple'})"


@pytest.mark.parametrize("args, words", [
    (["--utterance", "go away"], ["--utterance = 'go away'", "not-that"]),
    (["--referents", "kiwi"], ["--referents[0] = 'kiwi'", "apple or pear"]),
    (["--referents", "2"], ["--referents[0] = '2'", "does not see fruit 2"]),
    (["--step", "99"], ["--step = 99", "0..12"]),
    (["--iota0", "mine"], ["--iota0 = 'mine'", "privateself"]),
    (["--noise", "2"], ["--noise", "out of range"]),
])
def test_refused_input(capsys, args, words):
    argv = list(FIG1)
    for i in range(0, len(args), 2):
        flag = args[i]
        if flag in argv:
            j = argv.index(flag)
            end = j + 2 if flag != "--referents" else len(argv)
            argv[j:end] = [flag, args[i + 1]]
        else:
            argv += [flag, args[i + 1]]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("publicself")
    for w in words:
        assert w in err, (w, err)


def test_unknown_episode(capsys):
    assert main(["interpret", "nowhere.json", "--utterance", "this", "--referents", "apple"]) == 2
    err = capsys.readouterr().err
    assert "episode = 'nowhere.json'" in err and "figure1" in err and "simple_pi_a" in err

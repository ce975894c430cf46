"""The trial store on its own: validation messages, all-or-nothing transactions, durability
across reopening, practice kept apart."""

from __future__ import annotations

import pytest

from ppl_publicself.study import TrialError, TrialStore, validate_trials

EPS, PRAC = {"a": 3, "b": 2}, {"practice": 2}


def t(**kw):
    return {"participant": "p", "episode": "a", "step": 0, "p_apple": 0.5, "rt_ms": 10, **kw}


def test_validation_names_field_value_and_fix():
    with pytest.raises(TrialError) as e:
        validate_trials([t(), t(step=1), t(episode="c")], EPS, PRAC)
    assert e.value.field == "[2].episode" and e.value.value == "c" and "a, b" in e.value.hint
    with pytest.raises(TrialError) as e:
        validate_trials(t(p_apple=float("inf")), EPS)
    assert e.value.field == "p_apple" and "finite" in e.value.hint
    with pytest.raises(TrialError) as e:
        validate_trials(t(participant="a\nb"), EPS)
    assert e.value.field == "participant"
    with pytest.raises(TrialError) as e:
        validate_trials([t()] * 5001, EPS)
    assert e.value.status == 413
    assert validate_trials(t(step=2, p_apple=1, rt_ms=0), EPS)[0]["p_apple"] == 1.0


def test_a_list_is_stored_all_or_nothing_and_survives_reopening(tmp_path):
    db = tmp_path / "s.sqlite"
    with TrialStore(db) as store:
        assert store.add(validate_trials([t(step=0), t(step=1)], EPS)) == {"stored": 2, "repeats": 0}
        with pytest.raises(TrialError) as e:
            store.add(validate_trials([t(step=2), t(step=0, p_apple=0.9)], EPS))
        assert e.value.status == 409
        assert store.count() == 2
        assert store.add(validate_trials([t(step=0), t(episode="practice", practice=True)], EPS, PRAC)) == \
            {"stored": 1, "repeats": 1}
    with TrialStore(db, readonly=True) as store:  # what was committed is on disk
        assert [(r["episode"], r["step"]) for r in store.rows()] == [("a", 0), ("a", 1)]
        assert store.count(practice=True) == 1
    with TrialStore(db) as store:
        assert store._db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_a_database_path_that_cannot_be_one_is_refused(tmp_path):
    from ppl_publicself.errors import InputError

    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError) as e:
        TrialStore(tmp_path / "file" / "s.sqlite")
    assert e.value.field == "--db" and "is a file" in e.value.hint
    with pytest.raises(InputError):
        TrialStore(tmp_path)  # a folder

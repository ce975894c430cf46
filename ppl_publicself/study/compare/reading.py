"""Reading and checking a judgments CSV, and telling where its rows came from."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ...errors import InputError
from ..stimuli import stimulus_key
from .episodes import episode_type

__all__ = ["REQUIRED_COLUMNS", "read_judgments", "data_label"]

#: the columns every judgments CSV has (in any order; others are kept and ignored)
REQUIRED_COLUMNS = ("participant", "episode", "step", "p_apple")


def _where(line: int, column: str) -> str:
    return f"line {line}, column {column!r}"


def read_judgments(source, episodes: Mapping[str, Any]):
    """Read and check a judgments table (a CSV path, or a pandas DataFrame); returns a DataFrame
    with the four :data:`REQUIRED_COLUMNS` typed (``participant`` str, ``episode`` str, ``step``
    int, ``p_apple`` float), a column ``type`` (the episode's type), ``source`` (``""`` where the
    file has none), ``rt_ms`` (NaN where the file has none) and ``line`` (the CSV line of the row: the
    header is line 1). Every episode must
    be in ``episodes`` (by name, or the site's opaque :func:`~ppl_publicself.study.stimuli.stimulus_id`)
    and every step in ``0 .. T - 1``; a participant answers one step once."""
    import pandas as pd

    df, where = _load(source)
    df.columns = [str(c).strip() for c in df.columns]
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise InputError("columns", list(df.columns), f"the judgments lack {', '.join(repr(c) for c in missing)}; "
                                                      f"the header needs {', '.join(REQUIRED_COLUMNS)}", source=where)
    if not len(df):
        raise InputError("judgments", where, "no rows below the header; there is nothing to compare")
    lines = np.arange(len(df)) + 2
    out = pd.DataFrame({"line": lines})
    part = df["participant"].astype(str).str.strip()
    for i in np.flatnonzero((part == "").to_numpy()):
        raise InputError(_where(lines[i], "participant"), df["participant"].iloc[i],
                         "an empty participant id; every answer needs the id of who gave it", source=where)
    out["participant"] = part.to_numpy()
    ep_names = df["episode"].astype(str).str.strip()
    key = stimulus_key(episodes)  # the experiment site's opaque episode ids, back to names
    ep_names = ep_names.map(lambda v: key.get(v, v))
    known = set(episodes)
    for i in np.flatnonzero(~ep_names.isin(known).to_numpy()):
        raise InputError(_where(lines[i], "episode"), df["episode"].iloc[i],
                         f"unknown episode; known: {', '.join(sorted(known))}; pass the episode's file with "
                         "--episodes FILE.json", source=where)
    out["episode"] = ep_names.to_numpy()
    steps = pd.to_numeric(df["step"].str.strip(), errors="coerce").to_numpy(dtype=float)
    for i in np.flatnonzero(~np.isfinite(steps) | (steps != np.round(steps))):
        raise InputError(_where(lines[i], "step"), df["step"].iloc[i],
                         "not a whole number; step is t, the row of the model's posterior (0 .. T - 1)", source=where)
    lengths = out["episode"].map({n: len(ep.actions) for n, ep in episodes.items()}).to_numpy()
    for i in np.flatnonzero((steps < 0) | (steps >= lengths)):
        raise InputError(_where(lines[i], "step"), df["step"].iloc[i],
                         f"out of range for episode {out['episode'].iloc[i]!r}, which has steps 0 .. {lengths[i] - 1} "
                         "(step t is after action t)", source=where)
    out["step"] = steps.astype(np.int64)  # whole numbers within an episode's steps: exact
    p = pd.to_numeric(df["p_apple"].str.strip(), errors="coerce").to_numpy(dtype=float)
    for i in np.flatnonzero(~np.isfinite(p)):
        raise InputError(_where(lines[i], "p_apple"), df["p_apple"].iloc[i],
                         "not a number; p_apple is a probability from 0 to 1", source=where)
    for i in np.flatnonzero((p < 0) | (p > 1)):
        hint = "a probability from 0 to 1" + ("; a slider's 0-100 value must be divided by 100" if p[i] <= 100 else "")
        raise InputError(_where(lines[i], "p_apple"), df["p_apple"].iloc[i], f"out of range: {hint}", source=where)
    out["p_apple"] = p
    dup = out.duplicated(["participant", "episode", "step"], keep=False).to_numpy()
    if dup.any():
        first = np.flatnonzero(dup)[0]
        same = out[(out["participant"] == out["participant"].iloc[first]) & (out["episode"] == out["episode"].iloc[first])
                   & (out["step"] == out["step"].iloc[first])]
        raise InputError(f"lines {', '.join(str(v) for v in same['line'])}", out["participant"].iloc[first],
                         f"participant {out['participant'].iloc[first]!r} answers episode {out['episode'].iloc[first]!r} "
                         f"step {int(out['step'].iloc[first])} more than once; keep one answer per step", source=where)
    out["source"] = df["source"].astype(str).str.strip().to_numpy() if "source" in df.columns else ""
    # reaction times where the file has them (the speeding rule reads them; NaN where missing)
    out["rt_ms"] = pd.to_numeric(df["rt_ms"].str.strip(), errors="coerce").to_numpy(dtype=float) \
        if "rt_ms" in df.columns else np.nan
    out["type"] = out["episode"].map({n: episode_type(ep) for n, ep in episodes.items()}).to_numpy()
    return out


def _load(source):
    """The judgments as a table of text (a CSV read with every value a string), and where from."""
    import pandas as pd

    if isinstance(source, pd.DataFrame):
        return source.astype(str).copy(), "judgments table"
    path = Path(source)
    where = str(path)
    if not path.is_file():
        raise InputError("judgments", where, "no such file; give the path of a judgments CSV with the columns "
                                             "participant, episode, step, p_apple")
    try:
        return pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True), where
    except UnicodeDecodeError as e:
        raise InputError("judgments", where, f"not UTF-8 text ({e.reason} at byte {e.start}); save the CSV as "
                                             "UTF-8") from None
    except pd.errors.EmptyDataError:
        raise InputError("judgments", where, "the file is empty; a judgments CSV has a header line "
                                             "participant,episode,step,p_apple and one line per answer") from None
    except pd.errors.ParserError as e:
        raise InputError("judgments", where, f"not a well-formed CSV ({' '.join(str(e).split())}); every line "
                                             "needs as many fields as the header") from None


def data_label(df) -> dict[str, Any]:
    """Where the judgments came from, as the ``source`` column says: ``data`` is ``"synthetic"``
    (every row labelled so), ``"experiment"`` (every row from the experiment), ``"mixed"``,
    ``"unlabelled"`` (no ``source`` column or empty values) or the one other value; ``text`` is
    the sentence the report uses. Only ``"experiment"`` is called participants' data."""
    sources = sorted(set(df["source"]))
    per = df.groupby("participant")["source"].agg(lambda s: "synthetic" if (s == "synthetic").all() else "other")
    n_syn, n_all = int((per == "synthetic").sum()), len(per)
    if sources == ["synthetic"]:
        data, text = "synthetic", (f"SYNTHETIC participants ({n_all}, drawn from a model by "
                                   "`ppl_publicself.study.synthetic`): not human data")
    elif sources == ["experiment"]:
        data, text = "experiment", f"judgments of {n_all} participants recorded by the experiment (source = experiment)"
    elif sources == [""]:
        data, text = "unlabelled", (f"judgments of {n_all} participants of unstated origin (the file has no source "
                                    "label; nothing here says whether they are people)")
    elif len(sources) == 1:
        data, text = sources[0], f"judgments of {n_all} participants whose source column says {sources[0]!r}"
    else:
        data, text = "mixed", (f"a MIX of sources ({', '.join(repr(s) for s in sources)}): {n_syn} of {n_all} "
                               "participants are synthetic")
    return {"data": data, "text": text, "sources": sources, "synthetic_participants": n_syn, "participants": n_all}

"""The stimuli of the paper's human study (section 5.1, figure 6): a static experiment site.

:func:`build_site` writes a self-contained folder that runs the experiment in a browser, served
by :mod:`ppl_publicself.study.server`, dropped into a hosting platform, or opened offline from
the disk. For each episode it draws the **observer's view frame by frame**: the observer's area
only (the same geometry as the model's observer, :func:`ppl_publicself.world.render.observer_view`,
at a larger scale than the figure panels), the fruits in it, and the actor when it is inside.
When the actor spawns in the observer's sight, a red arrow shows its heading, as in the paper
("When the actor spawned in the observer's sight at the beginning of each episode, a red arrow
indicated the direction of the actor").

Alignment of frames and the model's posterior
---------------------------------------------

An episode with ``T`` actions has poses ``0 .. T`` (``Episode.steps[k]`` is the state after
``k`` actions). The model's posterior, ``inference.infer(episode, spec, engine)``, has ``T`` rows:
row ``t`` is P(intention | what the observer saw up to and including action ``t``), i.e. after
action ``t``, when the actor stands at pose ``t + 1``. So the experiment has **one trial per
posterior row**: trial ``(episode, step t)`` for ``t = 0 .. T - 1`` shows the observer's view of
the world at pose ``t + 1`` (after action ``t``), and the participant's answer at that trial is
compared with row ``t``. Before the first trial each episode opens with its **start frame**
(pose 0, before any action; arrow drawn if the actor is in sight), which is shown but not answered.
The manifest records, per frame, ``pose`` (= ``t + 1``), ``actor_visible`` (the observer sees
the actor in that frame) and ``action_observed`` (the observer saw action ``t``: the actor was in
sight before and after it, the posterior's ``action_observed[t]``).

The site
--------

::

    site/
      index.html             the experiment page (jsPsych, vendored under vendor/)
      experiment.js, experiment.css
      manifest.js            the manifest as a script (so the page runs from file:// too)
      manifest.json          every frame tied to (episode id, step t); the alignment in words
      field.png              the whole field with both areas (the instructions' picture)
      frames/ID/start.png    the start frame of episode ID
      frames/ID/tTTT.png     the frame of trial (ID, t)
      vendor/                jsPsych's distribution files, their licence, VENDORED.md

The practice episode (:func:`practice_episode`, constructed, not one of the study's episodes) is
listed apart in the manifest (``practice``); its answers are sent with ``practice: true`` and
kept apart by the store. Episodes appear under **opaque ids** (:func:`stimulus_id`: ``ep-`` and
12 hex digits of the episode's SHA-256), in frame URLs, the manifest and the stored trials: the
page is public to its participants, so nothing there names the actor's target or policy. The
manifest gives each episode's type, seed and full SHA-256; the experimenter's episode files are
the key (:func:`stimulus_key`), with which ``experiment export`` and ``compare`` put the names back.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from importlib import resources
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from ..errors import InputError
from ..world import geometry, render
from ..world.config import WorldConfig
from ..world.episode import Episode
from ..world.scenario import read_json_file

__all__ = ["build_site", "practice_episode", "observer_frame", "field_picture", "load_manifest", "stimulus_id",
           "stimulus_key",
           "MANIFEST_FORMAT", "MANIFEST_VERSION", "SCALE", "QUESTION", "SITE_ENTRIES", "ALIGNMENT"]

MANIFEST_FORMAT = "ppl-publicself-experiment"
MANIFEST_VERSION = 2  # 2: episodes under opaque ids, no policy
SCALE = 56  # pixels per cell in the frames (the figure panels use 24)
PRACTICE_NAME = "practice"
QUESTION = "How likely is it that the robot wants an apple?"
ALIGNMENT = ("Trial (episode, step t), t = 0 .. T-1 for an episode of T actions, is row t of the model's "
             "posterior inference.infer(episode, ...): after action t. Its frame is the observer's view at "
             "pose t + 1 (the world after action t). Each episode opens with its start frame (pose 0, before "
             "any action), shown but not answered.")
#: what a built site holds (an earlier site holding only these is replaced whole)
SITE_ENTRIES = ("index.html", "experiment.js", "experiment.css", "manifest.js", "manifest.json", "field.png",
                "frames", "vendor")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_ARROW = (220, 20, 30)


def _asset_root():
    return resources.files("ppl_publicself") / "study" / "assets"


def practice_episode(config: WorldConfig | None = None) -> Episode:
    """The practice episode: constructed, short, not among the study's episodes. The actor spawns
    inside the observer's area facing east, an apple ahead of it, and walks straight to it."""
    from ..world import Scenario, replay

    cfg = config or WorldConfig()
    sc = Scenario.from_dict({
        "fruits": [{"kind": "apple", "cell": [4, 14]}, {"kind": "apple", "cell": [0, 22]},
                   {"kind": "pear", "cell": [6, 10]}, {"kind": "pear", "cell": [1, 3]}],
        "actor": {"cell": [4, 10], "heading_deg": 0}}, cfg)
    ep = replay(sc, [0] * 12, cfg, target="apple", policy="constructed:practice")
    ep.meta = {**ep.meta, "name": PRACTICE_NAME, "episode_type": "practice"}
    return ep


def _in_sight(config: WorldConfig, pose) -> bool:
    return bool(geometry.in_area(np.asarray(pose[:2], float), config.area_bounds()))


def _draw_arrow(img: np.ndarray, config: WorldConfig, pose, scale: int) -> np.ndarray:
    """A red arrow from the actor's centre along its heading, on an observer view of ``scale``."""
    from PIL import Image, ImageDraw

    x0, _, _, y1 = config.area_bounds()
    x, y, h = (float(v) for v in pose[:3])
    px, py = (x - x0) * scale, (y1 - y) * scale
    length = 1.6 * scale
    tx, ty = px + length * math.cos(h), py - length * math.sin(h)
    im = Image.fromarray(img)
    d = ImageDraw.Draw(im)
    start = (px + 0.45 * scale * math.cos(h), py - 0.45 * scale * math.sin(h))
    d.line([start, (tx, ty)], fill=_ARROW, width=max(3, scale // 9))
    head, spread = 0.42 * scale, math.radians(28)
    pts = [(tx, ty)] + [(tx - head * math.cos(h + s), ty + head * math.sin(h + s)) for s in (spread, -spread)]
    d.polygon(pts, fill=_ARROW)
    return np.asarray(im)


def observer_frame(config: WorldConfig, scenario, pose, *, arrow: bool = False, scale: int = SCALE) -> np.ndarray:
    """The observer's view (its area only) at ``pose``, at ``scale`` pixels per cell, with the red
    heading arrow when ``arrow`` and the actor is in sight."""
    img = render.observer_view(config, scenario, pose, scale=scale)
    if arrow and _in_sight(config, pose):
        img = _draw_arrow(img, config, pose, scale)
    return img


def field_picture(episode: Episode, *, scale: int = 40) -> np.ndarray:
    """The whole field seen from above for the instructions: the observer's area (blue, framed),
    the actor (blue disk) with its field of view (yellow), apples (red) and pears (green)."""
    return render.birds_eye(episode.config, episode.scenario, episode.poses[0], scale=scale)


def _episode_name(ep: Episode, path: str | None) -> str:
    name = Path(path).stem if path else ep.meta.get("name")  # a file is named by its file name
    if not name or not _NAME.match(str(name)):
        raise InputError("--episodes", path or name, "an episode is named by its file name: letters, "
                         "digits, '_', '.', '-' (at most 64, starting with a letter or digit); rename the file")
    if name == PRACTICE_NAME:
        raise InputError("--episodes", path or name, f"'{PRACTICE_NAME}' is the practice episode's name; rename the file")
    return str(name)


def _digest(ep: Episode) -> str:
    return hashlib.sha256(json.dumps(ep.to_dict(), sort_keys=True).encode()).hexdigest()


def stimulus_id(ep: Episode) -> str:
    """The opaque name an episode has in a site (its frames' folder, its trials' ``episode``):
    ``ep-`` and the first 12 hex digits of the SHA-256 of the episode. It reveals nothing about the
    actor's target to a participant who reads the page; the experimenter's episode files are the
    key (:func:`stimulus_key`)."""
    return "ep-" + _digest(ep)[:12]


def stimulus_key(episodes) -> dict[str, str]:
    """``{stimulus id: name}`` of episodes ``{name: Episode}``: how the data's opaque episode
    ids map back to the episodes' names (``compare`` and ``experiment export`` read it)."""
    return {stimulus_id(ep): name for name, ep in dict(episodes).items()}


def shipped_key() -> dict[str, str]:
    """:func:`stimulus_key` of the six shipped episodes."""
    return stimulus_key({n: ep for ep, n in _default_episodes()})


def _write_episode(stage: Path, name: str, ep: Episode, scale: int) -> dict:
    """Render one episode's start frame and trial frames into ``stage/frames/name``; its manifest
    entry (``name`` is the opaque id the page shows; the practice episode keeps its name)."""
    folder = stage / "frames" / name
    folder.mkdir(parents=True)
    poses = ep.poses
    sees = ep.flags("observer_sees_actor")
    T = len(ep.actions)
    spawn_in_sight = bool(sees[0])
    render.save_png(observer_frame(ep.config, ep.scenario, poses[0], arrow=spawn_in_sight, scale=scale),
                    folder / "start.png")
    frames = []
    for t in range(T):
        arrow = spawn_in_sight and t == 0  # the actor has just spawned: show where it faces
        render.save_png(observer_frame(ep.config, ep.scenario, poses[t + 1], arrow=arrow, scale=scale),
                        folder / f"t{t:03d}.png")
        frames.append({"step": t, "image": f"frames/{name}/t{t:03d}.png", "pose": t + 1,
                       "actor_visible": bool(sees[t + 1]), "action_observed": bool(sees[t] and sees[t + 1]),
                       "arrow": arrow})
    meta = ep.meta
    return {"name": name, "type": meta.get("episode_type"), "seed": ep.seed,
            "n_steps": T, "sha256": _digest(ep), "spawn_in_sight": spawn_in_sight,
            "start": {"image": f"frames/{name}/start.png", "pose": 0}, "frames": frames}


def _default_episodes() -> list[tuple[Episode, str]]:
    from ..paper.episodes import SHIPPED, shipped_episode

    return [(shipped_episode(n), n) for n in SHIPPED]


def build_site(out: str | Path, episodes: Sequence[str | Path] = (), *, shipped: bool = True,
               scale: int = SCALE, field: str = "--out", key: dict | None = None,
               config: str | Path | dict | None = None) -> dict:
    """Write the experiment site into folder ``out`` (staged aside and swapped in whole: an
    interrupted build leaves an earlier site as it was) and return its manifest.

    ``episodes`` are episode files to add to the six shipped ones (``shipped=False``: instead of
    them). Every file is loaded and checked (:meth:`Episode.load`) before anything is drawn. The
    site names each episode by its opaque :func:`stimulus_id`; ``key``, a dict, receives
    ``{id: name}`` (the name is the file's stem, or the shipped episode's name). ``config`` is
    the study configuration (a JSON file or a dict, :mod:`ppl_publicself.study.config`; the
    defaults without one): consent, comprehension check, end questions, debrief, completion,
    checked before anything is written and put in the manifest (``study``)."""
    from .config import check_config, load_config

    study = check_config(config) if isinstance(config, dict) else load_config(config)
    from ..output import check_folder_writable, json_text, output_folder, write_json, write_text

    check_folder_writable(out, field, known=SITE_ENTRIES)
    chosen = _default_episodes() if shipped else []
    for p in episodes:
        ep = Episode.load(p)
        chosen.append((ep, _episode_name(ep, str(p))))
    if not chosen:
        raise InputError("--episodes", list(map(str, episodes)), "no episodes to show; give episode files")
    names = [n for _, n in chosen]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError("--episodes", dup[0], "two episodes have this name; episodes are told apart by name "
                         "(the file name), so rename one of the files")
    ids = [stimulus_id(ep) for ep, _ in chosen]
    if len(set(ids)) != len(ids):
        twin = next(n for (ep, n), i in zip(chosen, ids) if ids.count(i) > 1)
        raise InputError("--episodes", twin, "the same episode is given twice (under two names); give it once")
    if study["catch_trials"] > len(chosen) - 1:
        raise InputError("catch_trials", study["catch_trials"], f"at most {len(chosen) - 1} with {len(chosen)} "
                         "episodes (one at the start of an episode, never the first)")
    if key is not None:
        key.update(zip(ids, names))
    practice = practice_episode()
    with output_folder(out, field, known=SITE_ENTRIES) as stage:
        entries = [_write_episode(stage, stimulus_id(ep), ep, scale) for ep, n in chosen]
        prac = _write_episode(stage, PRACTICE_NAME, practice, scale)
        render.save_png(field_picture(practice), stage / "field.png")
        cfg = practice.config
        manifest = {
            "format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "alignment": ALIGNMENT,
            "question": QUESTION, "slider": {"min": 0, "max": 100, "start": 50, "p_apple": "slider / 100"},
            "scale_px_per_cell": scale,
            "observer_area": dict(zip(("x_min", "x_max", "y_min", "y_max"), cfg.area_bounds())),
            "field": {"image": "field.png", "cols": cfg.cols, "rows": cfg.rows},
            "episodes": entries, "practice": prac, "study": study,
            "n_trials": sum(e["n_steps"] for e in entries),
        }
        write_json(stage / "manifest.json", manifest)
        write_text(stage / "manifest.js", "// written by `publicself experiment build`: the manifest, for file:// use\n"
                   "window.PUBLICSELF_MANIFEST = " + json_text(manifest) + ";\n")
        _copy_assets(stage)
    return manifest


def _copy_assets(stage: Path) -> None:
    """The page, its script and style, and the vendored jsPsych files, from the package."""
    root = _asset_root()
    for name in ("index.html", "experiment.js", "experiment.css"):
        (stage / name).write_bytes(root.joinpath(name).read_bytes())
    (stage / "vendor").mkdir()
    for f in (root / "vendor").iterdir():  # Traversable: works from a wheel, a zip or a source tree
        if f.is_file():
            (stage / "vendor" / f.name).write_bytes(f.read_bytes())


def load_manifest(site: str | Path, field: str = "site") -> dict:
    """The manifest of a built site, checked to be one (an :class:`InputError` naming ``field`` if not)."""
    path = Path(site) / "manifest.json"
    hint = "a folder written by `publicself experiment build --out FOLDER`"
    if not Path(site).is_dir():
        raise InputError(field, str(site), f"is not a folder; give {hint}")
    if not path.exists():
        raise InputError(field, str(site), f"has no manifest.json; give {hint}")
    try:  # strict JSON: no NaN or Infinity, no number beyond a float, bounded digits and nesting
        m = read_json_file(path, InputError, "manifest")
    except InputError as e:
        raise InputError(field, str(site), f"its manifest.json is not a valid manifest ({e.hint}: {e.field} = "
                         f"{str(e.value)[:40]}); rebuild it with `publicself experiment build`") from None
    if not isinstance(m, dict) or m.get("format") != MANIFEST_FORMAT or m.get("version") != MANIFEST_VERSION:
        raise InputError(field, str(site), f"its manifest.json is not a {MANIFEST_FORMAT} manifest version "
                         f"{MANIFEST_VERSION}; give {hint}")
    steps_by_episode(m, source=str(path))  # the episodes' shape, checked once here
    return m


#: the most steps one manifest episode may have (a shipped episode has at most a few hundred)
MAX_MANIFEST_STEPS = 100_000


def _manifest_episode(e, field: str, source: str | None) -> tuple[str, int]:
    """``(name, n_steps)`` of one manifest episode entry, checked."""
    fix = "rebuild the site with `publicself experiment build`"
    if not isinstance(e, dict):
        raise InputError(field, e, f"an object with 'name' and 'n_steps'; {fix}", source=source)
    name, n = e.get("name"), e.get("n_steps")
    if not isinstance(name, str) or not name:
        raise InputError(f"{field}.name", name, f"a non-empty episode name; {fix}", source=source)
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_MANIFEST_STEPS:
        raise InputError(f"{field}.n_steps", n, f"a whole number of steps from 1 to {MAX_MANIFEST_STEPS:,}; {fix}",
                         source=source)
    return name, n


def steps_by_episode(manifest: dict, *, source: str | None = None) -> tuple[dict[str, int], dict[str, int]]:
    """``({name: n_steps} of the study's episodes, {name: n_steps} of the practice episode})``.

    A malformed manifest (no ``episodes``, not a non-empty list of ``{"name", "n_steps"}``
    objects, a step count that is not a whole number, a repeated name, a ``practice`` that is not
    one such object) is an :class:`InputError` naming the field."""
    fix = "rebuild the site with `publicself experiment build`"
    entries = manifest.get("episodes") if isinstance(manifest, dict) else None
    if not isinstance(entries, list) or not entries:
        raise InputError("episodes", entries, f"a non-empty list of episodes; {fix}", source=source)
    eps: dict[str, int] = {}
    for i, e in enumerate(entries):
        name, n = _manifest_episode(e, f"episodes[{i}]", source)
        if name in eps:
            raise InputError(f"episodes[{i}].name", name, f"each episode once; {fix}", source=source)
        eps[name] = n
    p = manifest.get("practice")
    if p is None:
        return eps, {}
    name, n = _manifest_episode(p, "practice", source)
    return eps, {name: n}


def episode_order(seed: int, names: Iterable[str]) -> list[str]:
    """The order the page shows ``names`` in for order seed ``seed``: a Fisher-Yates shuffle driven
    by mulberry32(seed), the same generator as ``experiment.js`` (so an order can be re-derived
    from the seed the page records)."""
    names = list(names)
    state = int(seed) & 0xFFFFFFFF

    def rand() -> float:
        nonlocal state
        state = (state + 0x6D2B79F5) & 0xFFFFFFFF
        z = state
        z = ((z ^ (z >> 15)) * (z | 1)) & 0xFFFFFFFF
        z ^= (z + (((z ^ (z >> 7)) * (z | 61)) & 0xFFFFFFFF)) & 0xFFFFFFFF
        return ((z ^ (z >> 14)) & 0xFFFFFFFF) / 4294967296

    for i in range(len(names) - 1, 0, -1):
        j = int(rand() * (i + 1))
        names[i], names[j] = names[j], names[i]
    return names

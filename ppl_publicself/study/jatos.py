"""The experiment as a JATOS study archive (``publicself experiment build --target jatos --out
study.jzip``), to import into a lab's or a hosted JATOS server.

A JZIP is a ZIP holding the study's assets folder and a ``.jas`` file, the study's properties in
JSON (format version 3: ``uuid``, ``title``, ``dirName``, ``componentList``, ``batchList``, ...,
as JATOS documents it). The assets are the same site as ``experiment build`` writes; run inside
JATOS (its URLs hold ``/publix/``) the page loads ``jatos.js``, appends every trial and session
event to the component's result data as one JSON line each (``jatos.appendResultData``; kept in
the browser's queue until JATOS acknowledges it), and ends the study with
``jatos.endStudyAndRedirect`` to the configured completion URL (or ``jatos.endStudy``). The UUIDs
are derived from the site's manifest, so the same build gives the same archive identity and a
re-import updates the study instead of adding another.
"""

from __future__ import annotations

import hashlib
import io
import tempfile
import uuid
import zipfile
from pathlib import Path

from ..errors import InputError

__all__ = ["build_jatos", "JAS_VERSION", "WORKER_TYPES"]

JAS_VERSION = "3"
#: the worker types the default batch allows: study links for single and multiple runs,
#: personal and general (Prolific's participants come through a general single link)
WORKER_TYPES = ["Jatos", "PersonalSingle", "PersonalMultiple", "GeneralSingle", "GeneralMultiple"]


def _uuid(seed: str, what: str) -> str:
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"ppl-publicself:{seed}:{what}"))


def build_jatos(out, episodes=(), *, shipped: bool = True, config=None, key: dict | None = None) -> dict:
    """Write the JATOS study archive ``out`` (a ``.jzip`` file); returns the study properties
    (the ``.jas`` content). The site inside is :func:`~ppl_publicself.study.stimuli.build_site`'s."""
    from ..output import check_writable, json_text, write_bytes
    from .stimuli import build_site

    out = Path(out)
    if out.suffix != ".jzip":
        raise InputError("--out", str(out), "a JATOS study archive is a .jzip file, e.g. --out study.jzip")
    check_writable(out, "--out")
    with tempfile.TemporaryDirectory(prefix="publicself-jatos-") as tmp:
        site = Path(tmp) / "site"
        manifest = build_site(site, episodes, shipped=shipped, config=config, key=key)
        seed = hashlib.sha256(json_text(manifest).encode()).hexdigest()[:16]
        dir_name = f"publicself_{seed}"
        study = manifest["study"]
        jas = {"version": JAS_VERSION, "data": {
            "uuid": _uuid(seed, "study"), "title": study["title"],
            "description": f"PublicSelf observer study: {len(manifest['episodes'])} episodes, {manifest['n_trials']} "
                           "frames per participant (built by publicself experiment build --target jatos).",
            "groupStudy": False, "linearStudy": False, "allowPreview": False, "dirName": dir_name,
            "comments": "", "jsonData": None, "endRedirectUrl": study["completion"]["url"] or "",
            "studyEntryMsg": None,
            "componentList": [{"uuid": _uuid(seed, "component"), "title": "Experiment", "htmlFilePath": "index.html",
                               "reloadable": True, "active": True, "comments": "", "jsonData": None}],
            "batchList": [{"uuid": _uuid(seed, "batch"), "title": "Default", "active": True, "maxActiveMembers": None,
                           "maxTotalMembers": None, "maxTotalWorkers": None, "allowedWorkerTypes": WORKER_TYPES,
                           "comments": None, "jsonData": None}],
        }}
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(f"{dir_name}.jas", json_text(jas, indent=1) + "\n")
            for p in sorted(site.rglob("*")):
                if p.is_file():
                    z.write(p, f"{dir_name}/{p.relative_to(site).as_posix()}")
        write_bytes(out, buf.getvalue(), "--out")
    return jas

"""Fixtures of the human-study tests: one built site per session and a lab server per test."""

from __future__ import annotations

import os
import sys

import pytest

from ppl_publicself.study import LabServer, build_site

sys.path.insert(0, os.path.dirname(__file__))  # _lab.py: the bounded HTTP client of these tests


@pytest.fixture(scope="session")
def site(tmp_path_factory):
    """A site of the six shipped episodes (built once)."""
    out = tmp_path_factory.mktemp("study") / "site"
    build_site(out)
    return out


@pytest.fixture
def lab(site, tmp_path):
    """A lab server on a free port of 127.0.0.1, storing into a new database."""
    with LabServer(site, tmp_path / "study.sqlite", port=0).start() as server:
        yield server



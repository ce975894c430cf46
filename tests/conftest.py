"""Shared fixtures. Every test starts from fixed seeds."""

import os
import random
import sys

import numpy as np
import pytest

import ppl_publicself  # noqa: F401  (registers the environment)

sys.path.insert(0, os.path.dirname(__file__))  # shared test helpers (_episodes.py)


@pytest.fixture(autouse=True)
def _seed_everything():
    random.seed(0)
    np.random.seed(0)
    try:
        import torch

        torch.manual_seed(0)
    except ImportError:  # pragma: no cover
        pass
    yield


@pytest.fixture
def minimal_scenario_dict():
    """The minimal scenario form of the documentation, verbatim."""
    return {
        "fruits": [
            {"kind": "apple", "cell": [3, 12]},
            {"kind": "apple", "cell": [5, 2]},
            {"kind": "pear", "cell": [1, 20]},
            {"kind": "pear", "cell": [6, 24]},
        ],
        "actor": {"cell": [3, 8], "heading_deg": 90},
    }

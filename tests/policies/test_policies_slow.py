"""The full evaluations behind the README's table (slow: run with `make test-all`)."""

import pytest

from ppl_publicself.policies import evaluate, load_actor

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name,target,floor", [("pi_meta", "apple", 0.90), ("pi_meta", "pear", 0.90),
                                               ("pi_a", "apple", 0.85), ("pi_p", "pear", 0.85)])
def test_shipped_policy_success_rate_on_500_scenarios(name, target, floor):
    res = evaluate(load_actor(name, target=target), episodes=500, seed=0, target=target)
    assert res["success_rate"] >= floor, res

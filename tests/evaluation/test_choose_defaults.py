"""scripts/choose_defaults.py: the mean column counts a group of worlds as one world."""

import pytest


@pytest.fixture(scope="module")
def choose_defaults(repo_script):
    return repo_script("choose_defaults")


def test_a_group_of_worlds_counts_once(choose_defaults):
    successes = {"replayed": 80.0, "streets": 70.0, "rows": 60.0, "mined": 50.0, "moved": 40.0}
    assert choose_defaults.world_mean(successes, {}) == pytest.approx(60.0)
    one = choose_defaults.world_mean(successes, {"real": "mined,moved"})
    assert one == pytest.approx((80 + 70 + 60 + 45) / 4)
    with pytest.raises(SystemExit, match="unknown worlds: kitti"):
        choose_defaults.world_mean(successes, {"real": "mined,kitti"})

"""SPL and SoftSPL with the habitat-lab definitions."""

import pytest

from sgnav.metrics import soft_spl, spl


def test_spl_is_zero_on_failure_and_ratio_on_success():
    assert spl(False, 5.0, 5.0) == 0.0
    assert spl(True, 5.0, 10.0) == pytest.approx(0.5)
    assert spl(True, 5.0, 4.0) == pytest.approx(1.0)  # a path shorter than d0 is capped at 1


def test_soft_spl_rewards_progress_without_success():
    assert soft_spl(2.5, 5.0, 5.0) == pytest.approx(0.5)
    assert soft_spl(0.0, 5.0, 10.0) == pytest.approx(0.5)
    assert soft_spl(8.0, 5.0, 3.0) == 0.0  # ended farther than it started

"""scripts/bench_continuous.py's paired verdict on issue 24's 0.85 (the statistics alone, on
made-up ratios: no timing here): each level's median judged by its own distribution-free
interval, the A/A pairs as a check of the pairing."""

import importlib.util
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location(
        "bench_continuous", ROOT / "scripts" / "bench_continuous.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_median_interval_is_the_sign_tests_order_statistics(bench):
    # the sign test's tables: n = 30 at 95 % is the 10th and 21st of the sorted values. By
    # hand: n = 5 has none (P(B = 0) = 1/32 > 0.025), n = 6 is the extremes (1/64 <= 0.025)
    xs = [float(v) for v in range(30, 0, -1)]  # 30 .. 1, unsorted on purpose
    assert bench.median_interval(xs) == (10.0, 21.0)
    assert bench.median_interval([1.0, 2.0, 3.0, 4.0, 5.0]) == (-math.inf, math.inf)
    assert bench.median_interval([3.0, 1.0, 2.0, 6.0, 5.0, 4.0]) == (1.0, 6.0)


SPREAD = [0.6, 0.7, 0.8, 0.9, 1.0, 1.0, 1.1, 1.2, 1.3, 1.4] * 3  # median 1, 30 pairs


def test_a_median_just_above_the_target_with_wide_pairs_is_not_resolved(bench):
    """The A/A median is exactly 1, so a rule with the A/A median's distance from 1 as the
    margin says "met" for a median of 0.87; the pairs spread 0.52-1.22, and the level's
    interval (the 10th and 21st: 0.9 and 1.2 times 0.87) holds 0.85."""
    level = [0.87 * x for x in SPREAD]
    got = bench.verdict({"medium": level}, SPREAD)
    assert got.startswith("not resolved"), got


def test_tight_pairs_give_a_verdict_either_way(bench):
    above = [0.90 + 0.002 * i for i in range(30)]
    below = [0.70 + 0.002 * i for i in range(30)]
    assert bench.verdict({"low": above, "high": above}, SPREAD) == "met"
    assert bench.verdict({"low": above, "high": below}, SPREAD).startswith("NOT met (high")


def test_a_biased_pairing_is_not_resolved(bench):
    aa = [1.2 + 0.002 * i for i in range(30)]  # the noiseless robot 20 % faster than itself
    got = bench.verdict({"low": [0.95] * 30}, aa)
    assert got.startswith("not resolved (the A/A"), got

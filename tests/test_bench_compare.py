"""benchmarks/compare.py's verdicts, on measurements written here: a row is "same" only when both
medians are equal, "~" when the ratio lies within the rounds' spread, DIFF beyond it."""

import math
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # benchmarks/ is not installed: `python -m pytest` from the checkout finds it
    sys.path.insert(0, str(REPO))

from benchmarks.compare import spread, table  # noqa: E402


def test_spread_is_the_range_over_the_median():
    assert spread([9.0, 10.0, 12.0]) == (12.0 - 9.0) / 10.0
    assert spread([0.5, 0.5]) == 0.0
    assert spread([0.0, 0.0]) == 0.0
    assert math.isinf(spread([-1.0, 0.0, 1.0]))


def test_table_medians_ratio_and_verdicts():
    base = {"eval ms": ("ms", [10.0, 11.0, 12.0]), "score": ("", [0.9645, 0.9645, 0.9645]),
            "rate": ("evals/s", [100.0, 101.0, 99.0]), "gone": ("s", [1.0])}
    head = {"eval ms": ("ms", [11.5, 10.5, 12.5]), "score": ("", [0.9645, 0.9645, 0.9645]),
            "rate": ("evals/s", [150.0, 151.0, 149.0]), "new": ("s", [2.0])}
    lines = {line["row"]: line for line in table({"core": {0: base, 1: head}}, ["b", "h"], None)}
    assert lines["eval ms"]["base"] == 11.0 and lines["eval ms"]["head"] == 11.5
    assert lines["eval ms"]["ratio"] == 11.5 / 11.0
    assert lines["eval ms"]["noise"] == max(2.0 / 11.0, 2.0 / 11.5)
    assert lines["eval ms"]["verdict"] == "~"           # 4.5% apart, rounds spread over 18%
    assert lines["score"]["verdict"] == "same" and lines["score"]["ratio"] == 1.0
    assert lines["rate"]["verdict"] == "DIFF"           # 1.5x, rounds within 2%
    assert lines["gone"]["verdict"] == "base only" and lines["new"]["verdict"] == "head only"
    only = table({"core": {0: base, 1: head}}, ["b", "h"], r"^(score|new)$")
    assert [line["row"] for line in only] == ["score", "new"]

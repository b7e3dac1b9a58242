"""The report read back (issue 28 §3–4): report/consistency.py finds every kind of
contradiction between a table, its caption and its numbers that a newcomer met — each planted
here in a small Markdown report — and finds none in a clean one. tests/test_report.py runs the
same check on the report of a real run."""

from __future__ import annotations

import pytest

from report.consistency import check_markdown, tables

CLEAN = """# report

**Words.** sgm = shifted geometric mean; RSS = resident set size.

| instance | rank | method | meets task | share of gap | median solve time | against best |
|---|---:|---|---:|---:|---:|---|
| a | 1 | **fast** | 100 % | 98.0 % | 1 ms | best |
| a | 2 | slow | 100 % | +104.0 % | 40 ms | ×40 slower |
| a | – | wrong | 0 % | 20.0 % | 1 ms | ×1.2 faster |

*Table 1. Methods: ranked; sgm over 2 targets solved. Verdict: `meets_task`.*

| rank | backend | problems (targets) | solved | sgm of solve time over solved, shift 10 ms |
|---:|---|---:|---:|---:|
| 1 | x | 100 | 92 | 1 ms |
| 2 | y | 100 | 73 | 2 ms |

*Table 2. Solvers of `qp`: all 2 of its backends on the 100 targets they share. Verdict: `solved`.*

| family | method | best backend | its verdict |
|---|---|---|---:|
| f | qp | x | 92/100 targets solved |

*Table 3. Best solver. Verdict: `solved`.*
"""

PLANTED = {
    "bold_failing": ("| a | 1 | **fast** | 100 % |", "| a | 1 | **fast** | 0 % |", "in bold"),
    "rank_one_failing": ("| a | 1 | **fast** | 100 % |", "| a | 1 | fast | 0 % |", "rank 1"),
    "bold_not_first": ("| a | 2 | slow |", "| a | 2 | **slow** |", "in bold at rank 2"),
    "share_above_100": ("| 98.0 % |", "| 104.6 % |", "share above 100 %"),
    "count_over_total": ("92/100 targets", "120/100 targets", "more than its total"),
    "count_without_unit": ("92/100 targets solved", "92/100 solved", "names no unit"),
    "backwards_ratio": ("×40 slower", "time ×0.0251", "reads no way"),
    "bare_shift": ("over solved, shift 10 ms", "over solved (sh 10 ms)", "abbreviates the shift"),
    "scope": ("on the 100 targets they share", "on the 120 targets they share", "the caption says"),
    "abbreviation": ("sgm = shifted geometric mean; ", "", "'sgm' is used before"),
}


def test_a_clean_report_reads_back_without_contradiction():
    assert [len(t.rows) for t in tables(CLEAN)] == [3, 2, 1]
    assert check_markdown(CLEAN) == []


@pytest.mark.parametrize("fault", sorted(PLANTED))
def test_each_planted_contradiction_is_found(fault):
    old, new, words = PLANTED[fault]
    assert old in CLEAN
    found = check_markdown(CLEAN.replace(old, new, 1))
    assert any(words in f for f in found), (fault, found)


def test_a_share_above_100_explained_by_its_caption_is_accepted():
    md = CLEAN.replace("| 98.0 % |", "| 104.6 % |").replace(
        "Methods: ranked;", "Methods: ranked; a share above 100 % beats the yardstick;"
    )
    assert check_markdown(md) == []

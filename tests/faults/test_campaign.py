"""The fault campaign (issue 18) as tests: every class must end with 0 crashes, 0 hangs, 0
foreign exceptions, 0 partial output sets, 0 stale or wrong results and no refused input
over the memory budget. A fast subset by default; the full campaign with ``--slow``
(``benchmarks/faults.py`` prints its table)."""

from __future__ import annotations

import pytest

import campaign


def _clean(t: campaign.Tally) -> None:
    assert t.trials > 0
    assert t.bad == 0, (campaign.table([t]), t.notes)


def test_graph_fuzzing_fast():
    _clean(campaign.run_graph_fuzz(300, n_cli=3))


def test_cache_corruption_of_every_object_and_entry(tmp_path):
    t = campaign.run_cache_corruption(tmp_path)
    _clean(t)
    assert t.trials >= 20 and t.ok == t.trials


def test_a_few_bad_captures_fail_alone(tmp_path):
    t = campaign.run_bad_captures(tmp_path, names=["head-obj-index-past-end.obj", "manifest-deep",
                                                   "head-nul-in-path", "folder-link-to-root", "camera-inside-head"])
    _clean(t)
    assert t.refused == 5


@pytest.mark.slow
def test_every_bad_capture_class_fails_alone(tmp_path):
    t = campaign.run_bad_captures(tmp_path)
    _clean(t)
    assert t.trials >= 86 and t.refused >= 86


@pytest.mark.slow
def test_graph_fuzzing_ten_thousand_mutants():
    t = campaign.run_graph_fuzz(10_000, n_cli=50)
    _clean(t)
    assert t.trials >= 10_000


@pytest.mark.slow
def test_kill_9_at_twenty_random_moments(tmp_path):
    t = campaign.run_kills(tmp_path, 20)
    _clean(t)
    assert t.ok == 20


@pytest.mark.slow
def test_memory_abuse_under_a_capped_address_space(tmp_path):
    t = campaign.run_memory(tmp_path)
    _clean(t)
    assert t.refused == t.trials

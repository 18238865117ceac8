"""The warm-up: the controllers whose kernels compile longest start first, and the work
that follows an item runs as soon as it has compiled."""

import multiprocessing
import uuid

import pytest

from armbench.studies.scenario import builtin_scenario
from armbench.studies.warmup import _compile_rank, items_for, warm


def test_longest_compile_first():
    sc = builtin_scenario("paper")
    items = items_for(sc)
    assert [i[1] for i in items] == ["fuzzy", "pid", "mpc"]       # the scenario's order
    assert [i[1] for i in sorted(items, key=_compile_rank)] == ["mpc", "fuzzy", "pid"]


def test_unknown_type_last():
    doc = {"controllers": [{"name": "a", "type": "my.module:Law"}, {"name": "b", "type": "ltv_mpc"}]}
    items = [(doc, "a", "a", 1), (doc, "b", "b", 1), (doc, "a", "a in batches", 8)]
    assert [i[2] for i in sorted(items, key=_compile_rank)] == ["a in batches", "b", "a"]


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="no fork")
def test_follow_ups_run_once_their_item_compiled():
    """Work that follows an item runs in the compile workers and returns its results; once
    the set is marked as compiled, nothing follows (the caller runs it)."""
    items = [i for i in items_for(builtin_scenario("paper")) if i[1] == "pid"]
    extra = [(f"a no-op {uuid.uuid4().hex}", sum, ([0],))]     # a new set: not yet marked
    seen: list[str] = []

    def follow(label):
        seen.append(label)
        return [("k", "a sum", sum, ([1, 2],))] if label == "pid" else []

    got: dict = {}
    warm(items, processes=2, follow=follow, results=got, extra=extra)
    assert got == {"k": 3} and sorted(seen) == sorted(["pid", extra[0][0]])
    again: dict = {}
    warm(items, processes=2, follow=follow, results=again, extra=extra)
    assert again == {} and len(seen) == 2

"""The warm-up's order: the controllers whose kernels compile longest start first."""

from armbench.studies.scenario import builtin_scenario
from armbench.studies.warmup import _compile_rank, items_for


def test_longest_compile_first():
    sc = builtin_scenario("paper")
    items = items_for(sc)
    assert [i[1] for i in items] == ["fuzzy", "pid", "mpc"]       # the scenario's order
    assert [i[1] for i in sorted(items, key=_compile_rank)] == ["mpc", "fuzzy", "pid"]


def test_unknown_type_last():
    doc = {"controllers": [{"name": "a", "type": "my.module:Law"}, {"name": "b", "type": "ltv_mpc"}]}
    items = [(doc, "a", "a", 1), (doc, "b", "b", 1), (doc, "a", "a in batches", 8)]
    assert [i[2] for i in sorted(items, key=_compile_rank)] == ["a in batches", "b", "a"]

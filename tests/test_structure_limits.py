"""``files.toml_reader.structure_problem`` against the plain walk it replaced (which spelled every
node's dotted key as it went): the same verdict and message on random trees, limits included."""

from __future__ import annotations

from collections.abc import Mapping

from hypothesis import given, settings
from hypothesis import strategies as st

from excavsim.files import toml_reader
from excavsim.files.bounds import MAX_DEPTH, MAX_LIST, MAX_TEXT


def _plain(tree) -> str:
    stack = [(tree, "", 0)]
    while stack:
        node, where, depth = stack.pop()
        name = where or "the file"
        if isinstance(node, str) and len(node) > MAX_TEXT:
            return f"{name}: a text of at most {MAX_TEXT} characters, got {len(node)}"
        if isinstance(node, Mapping):
            items = [(f"{where}.{k}" if where else str(k), v) for k, v in node.items()]
            items += [(f"{where}.{k}" if where else str(k), k) for k in node]
        elif isinstance(node, list):
            if len(node) > MAX_LIST:
                return f"{name}: a list of at most {MAX_LIST} elements, got {len(node)}"
            items = [(f"{where}[{i}]", v) for i, v in enumerate(node)]
        else:
            continue
        if depth >= MAX_DEPTH:
            return f"{name}: tables and lists nested at most {MAX_DEPTH} levels deep"
        stack.extend((value, sub, depth + 1) for sub, value in items)
    return ""


_texts = st.one_of(st.text(max_size=3), st.just("x" * (MAX_TEXT + 1)))
_leaves = st.one_of(st.integers(), st.floats(allow_nan=False), st.booleans(), _texts)
_keys = st.one_of(st.text(min_size=1, max_size=3), st.just("k" * (MAX_TEXT + 1)), st.integers(0, 3))
_trees = st.recursive(
    _leaves,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(_keys, inner, max_size=4),
    ),
    max_leaves=40,
)


@settings(max_examples=400, deadline=None)
@given(_trees)
def test_the_same_verdict_as_the_plain_walk(tree):
    assert toml_reader.structure_problem(tree) == _plain(tree)


def test_the_limits_are_named_where_they_are_broken():
    deep: list = []
    node = deep
    for _ in range(MAX_DEPTH + 2):
        node.append([])
        node = node[0]
    assert toml_reader.structure_problem({"a": {"b": deep}}) == _plain({"a": {"b": deep}})
    assert "a.b[0]" in toml_reader.structure_problem({"a": {"b": deep}})
    long = {"machine": {"boom": [1.0] * (MAX_LIST + 1)}}
    assert toml_reader.structure_problem(long).startswith("machine.boom: a list of at most")
    assert toml_reader.structure_problem(["x" * (MAX_TEXT + 1)]).startswith("[0]: a text")
    assert toml_reader.structure_problem("x" * (MAX_TEXT + 1)).startswith("the file: a text")
    assert toml_reader.structure_problem({"a": [{"b": 1}]}) == ""


def test_a_value_written_deep_in_a_file_is_checked_at_its_depth():
    assert toml_reader.structure_problem([1.0], depth=MAX_DEPTH - 1) == ""
    assert "nested at most" in toml_reader.structure_problem([[1.0]], depth=MAX_DEPTH - 1)


def test_a_sweep_value_beyond_the_limits_is_an_invalid_row_worded_as_for_a_file():
    from excavsim.study.batch import sweep

    table = sweep("paper-levelling", vary={"controller.servo.kind": ["x" * (MAX_TEXT + 1)]})
    assert table.column("status").to_pylist() == ["invalid"]
    assert table.column("reason").to_pylist() == [
        f"paper-levelling run 0: controller.servo.kind: a text of at most {MAX_TEXT} characters, "
        f"got {MAX_TEXT + 1}"
    ]

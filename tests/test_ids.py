"""Robot-id lists (protocol/ids.py): ``format_ids`` and ``parse_ids`` are an inverse pair,
and every bad text is one ``InvalidIds`` naming it."""

from __future__ import annotations

import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vtpc.protocol.ids import MAX_IDS, InvalidIds, format_ids, parse_ids

ID_LISTS = st.lists(st.integers(0, 10_000), min_size=1, max_size=60, unique=True)
# runs of consecutive ids, as fleets have them: a few starts, each a stretch of 1-8 ids
RUNS = st.lists(st.tuples(st.integers(0, 500), st.integers(1, 8)), min_size=1, max_size=8).map(
    lambda runs: list(dict.fromkeys(i for a, n in runs for i in range(a, a + n)))
)


@given(st.one_of(ID_LISTS, RUNS).map(sorted))
def test_parse_undoes_format(ids: list[int]) -> None:
    assert parse_ids(format_ids(ids)) == ids


@given(st.one_of(ID_LISTS, RUNS))
def test_format_is_canonical_whatever_the_order(ids: list[int]) -> None:
    text = format_ids(ids)
    assert format_ids(parse_ids(text)) == text
    assert format_ids(reversed(ids)) == text
    assert parse_ids(text) == sorted(ids)


@pytest.mark.parametrize(
    ("ids", "text"),
    [
        ([3], "3"),
        ([0, 1], "0,1"),  # a run of two stays two ids
        ([0, 1, 2, 3, 7, 9, 10], "0-3,7,9,10"),
        (list(range(256)), "0-255"),
        ([5, 6, 7, 1, 2, 3], "1-3,5-7"),  # ascending, whatever the order given
        ({3, 2, 1}, "1-3"),  # a set
    ],
)
def test_format(ids: list[int] | set[int], text: str) -> None:
    assert format_ids(ids) == text


@pytest.mark.parametrize(
    ("text", "ids"),
    [
        ("3", [3]),
        ("0-3", [0, 1, 2, 3]),
        ("0,3,5-6", [0, 3, 5, 6]),
        (" 0 - 2 , 7 ", [0, 1, 2, 7]),  # what --id always took
        ("4-4", [4]),
        ("9,0", [9, 0]),  # the order written: the order an agent process hosts them
    ],
)
def test_parse(text: str, ids: list[int]) -> None:
    assert parse_ids(text) == ids


@pytest.mark.parametrize("bad", ["", "a", "3-1", "-2", "*", "1,", ",1", "1-", "0-3-5", "1.5"])
def test_a_bad_list_is_one_error_quoting_it(bad: str) -> None:
    with pytest.raises(
        InvalidIds, match=f"^robot ids {re.escape(repr(bad))}: expected K, A-B or a comma list"
    ):
        parse_ids(bad)


@pytest.mark.parametrize(("bad", "twice"), [("1,1", 1), ("0-3,2", 2), ("5,0-9", 5)])
def test_an_id_listed_twice_is_named(bad: str, twice: int) -> None:
    with pytest.raises(
        InvalidIds, match=f"^robot ids {re.escape(repr(bad))}: robot {twice} is listed twice$"
    ):
        parse_ids(bad)


def test_a_list_too_long_for_memory_is_refused_before_it_is_built() -> None:
    assert len(parse_ids(f"0-{MAX_IDS - 1}")) == MAX_IDS
    with pytest.raises(InvalidIds, match=f"^robot ids '0-9999999999': more than {MAX_IDS} ids$"):
        parse_ids("0-9999999999")  # 10^10 ids: ~300 GB as a list
    with pytest.raises(InvalidIds, match=f"more than {MAX_IDS} ids"):
        parse_ids(f"0-{MAX_IDS - 1},{MAX_IDS}")


@given(st.text(alphabet="0123456789-, x", max_size=12))
def test_any_text_parses_to_distinct_ids_or_raises_invalid_ids(text: str) -> None:
    try:
        ids = parse_ids(text)
    except InvalidIds as e:
        assert str(e).startswith(f"robot ids {text!r}: ")
        return
    assert ids and len(set(ids)) == len(ids) and min(ids) >= 0

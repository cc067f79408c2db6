"""The JSON value types' narrowing helpers, and the run directory's JSON conversion."""

from __future__ import annotations

import enum
import json
import math
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st
from pydantic import BaseModel

from cpartnr.errors import HIDDEN, redact_tree
from cpartnr.jsontypes import (
    JSONValue,
    as_float,
    as_float_or_none,
    as_int,
    as_list,
    as_object,
    as_str,
)
from cpartnr.runner.rundir import jsonable

SCALARS = st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text()
VALUES: st.SearchStrategy[JSONValue] = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(), inner, max_size=3),
    max_leaves=12,
)


@given(VALUES)
def test_each_helper_gives_the_value_of_its_shape_else_the_default(value: JSONValue) -> None:
    assert as_object(value) == (value if isinstance(value, dict) else {})
    assert as_list(value) == (value if isinstance(value, list) else [])
    assert as_str(value, "-") == (value if isinstance(value, str) else "-")
    number = isinstance(value, int | float) and not isinstance(value, bool)
    assert as_int(value, -1) == (value if number and isinstance(value, int) else -1)
    assert as_float(value, -1.0) == (float(value) if number else -1.0)
    assert as_float_or_none(value) == (float(value) if number else None)


def test_a_boolean_is_no_number_and_an_object_is_the_same_object() -> None:
    assert as_int(True, 7) == 7 and as_float(False, 2.5) == 2.5
    inner: JSONValue = {"a": [1]}
    assert as_object(inner) is inner


class Colour(enum.Enum):
    RED = "red"


class Options(BaseModel):
    colour: Colour = Colour.RED
    where: Path = Path("/tmp/x")


PLAIN = st.recursive(
    SCALARS | st.just(math.inf) | st.just(-math.inf) | st.builds(Path, st.text(min_size=1)),
    lambda inner: st.lists(inner, max_size=3).map(tuple) | st.dictionaries(st.text(), inner),
    max_leaves=12,
)


@given(PLAIN)
def test_jsonable_gives_json_that_survives_a_round_trip_and_is_a_fixed_point(value: object) -> None:
    plain = jsonable(value)
    assert json.loads(json.dumps(plain, allow_nan=False)) == plain
    assert jsonable(plain) == plain


def test_jsonable_turns_what_is_not_json_into_pydantics_json_form() -> None:
    config = {"range": math.inf, "shape": (1, 2), "options": Options(), "colour": Colour.RED}
    assert jsonable(config) == {
        "range": "inf",
        "shape": [1, 2],
        "options": {"colour": "red", "where": "/tmp/x"},
        "colour": "red",
    }


def test_redacting_a_json_object_hides_secret_fields_and_keeps_the_rest() -> None:
    config: JSONValue = {"llm": {"api_key": "sk-123456", "model": "m"}, "n": [1, "x"]}
    assert redact_tree(config) == {"llm": {"api_key": HIDDEN, "model": "m"}, "n": [1, "x"]}

"""The one validation helper: config fields checked from their annotations and their ``setting`` metadata."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import pytest

from warehouse_env.validation import check_dataclass, doc_of, parse_bool, setting
from warehouse_rl.algorithms.dqn import DQNConfig
from warehouse_rl.algorithms.tabular_q import QConfig


@dataclass(frozen=True, kw_only=True)
class Example:
    mode: Literal["a", "b"] = setting("a", "which one")
    maybe: Literal["x"] | None = setting(None, "an optional choice")
    flag: bool = setting(False, "on or off")
    count: int = setting(1, "how many", minimum=1)
    rate: float = setting(0.5, """a   rate,
        in the unit interval""", low=0.0, high=1.0)
    free: float = 3.0

    def __post_init__(self):
        check_dataclass(self)


@pytest.mark.parametrize("fields, error, message", [
    ({"mode": "c"}, ValueError, "unknown mode 'c': choose one of 'a', 'b'"),
    ({"maybe": "y"}, ValueError, "unknown maybe 'y': choose one of 'x'"),
    ({"flag": 1}, TypeError, "flag must be True or False, got 1"),
    ({"count": 0}, ValueError, "count must be >= 1, got 0"),
    ({"count": 1.0}, TypeError, "count must be an int, got 1.0"),
    ({"count": True}, TypeError, "count must be an int, got True"),
    ({"rate": 1.5}, ValueError, r"rate must be in \[0.0, 1.0\], got 1.5"),
    ({"rate": "0.5"}, TypeError, "rate must be a number, got '0.5'"),
])
def test_each_bad_field_is_one_clear_error(fields, error, message):
    with pytest.raises(error, match=f"^{message}$"):
        Example(**fields)


def test_good_fields_pass_and_the_docs_live_in_the_metadata():
    Example(mode="b", maybe="x", flag=True, count=3, rate=1, free=-7.0)
    docs = {f.name: doc_of(f) for f in dataclasses.fields(Example)}
    assert docs == {"mode": "which one", "maybe": "an optional choice", "flag": "on or off", "count": "how many",
                    "rate": "a rate, in the unit interval", "free": ""}


def test_every_learner_field_is_documented_and_checked_from_its_declaration():
    for cls in (QConfig, DQNConfig):
        assert all(doc_of(f) for f in dataclasses.fields(cls)), cls.__name__
    with pytest.raises(ValueError, match="unknown optimizer 'rmsprop': choose one of 'adam', 'sgd'"):
        DQNConfig(optimizer="rmsprop")
    with pytest.raises(ValueError, match=r"epsilon_decay must be in \[0.0, 1.0\], got 2"):
        QConfig(epsilon_decay=2)


@pytest.mark.parametrize("text, value", [("true", True), ("On", True), ("1", True), ("no", False), ("FALSE", False)])
def test_parse_bool_reads_the_usual_words(text, value):
    assert parse_bool(text) is value


def test_parse_bool_refuses_anything_else():
    with pytest.raises(ValueError, match="expected true or false, got 'maybe'"):
        parse_bool("maybe")

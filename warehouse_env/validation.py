"""One set of checks for every config dataclass and option: each bad value is one clear error.

The checks (:func:`check_int`, :func:`check_number`, :func:`check_choice`,
:func:`check_bool`) raise ``TypeError`` for a value of the wrong kind and
``ValueError`` for one out of range, naming the field and the value.
:func:`check_dataclass` runs them over every field of a config dataclass,
driven by the field's annotation (``Literal[...]`` choices, ``bool``, ``int``,
``float``) and its :func:`setting` metadata (the range, the field's
documentation), so that a field is declared, documented and checked in one
place. :func:`parse_bool` reads a true/false command-line word.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing

import numpy as np

TRUE_WORDS = ("true", "1", "yes", "on")
FALSE_WORDS = ("false", "0", "no", "off")


def setting(default, doc: str, *, low: float | None = None, high: float | None = None,
            minimum: int | None = None):
    """A dataclass field with its documentation and its range in the metadata.

    ``doc``: what the field means (the command line's help, the docs);
    ``low``, ``high``: the closed range of a number; ``minimum``: the least int.
    """
    limits = {key: value for key, value in (("low", low), ("high", high), ("minimum", minimum))
              if value is not None}
    return dataclasses.field(default=default, metadata={"doc": " ".join(doc.split()), **limits})


def doc_of(field: dataclasses.Field) -> str:
    """The documentation :func:`setting` gave a field ("" if none)."""
    return field.metadata.get("doc", "")


def check_int(name: str, value, *, minimum: int) -> int:
    """``value`` as an int, or a clear error unless it is an int >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def check_number(name: str, value, *, low: float = -math.inf, high: float = math.inf) -> float:
    """``value`` as a float, or a clear error unless it is a real number in ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {value!r}")
    if not low <= float(value) <= high:
        raise ValueError(f"{name} must be in [{low}, {high}], got {value}")
    return float(value)


def check_choice(name: str, value, choices: tuple) -> None:
    """A clear error unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}: choose one of {', '.join(map(repr, choices))}")


def check_bool(name: str, value) -> None:
    """A clear error unless ``value`` is True or False."""
    if not isinstance(value, bool):
        raise TypeError(f"{name} must be True or False, got {value!r}")


def parse_bool(text: str) -> bool:
    """A command-line word as a bool (true/false, 1/0, yes/no, on/off), or a ValueError."""
    lowered = text.strip().lower()
    if lowered in TRUE_WORDS or lowered in FALSE_WORDS:
        return lowered in TRUE_WORDS
    raise ValueError(f"expected true or false, got {text!r}")


def choices(hint) -> tuple | None:
    """The choices of a ``Literal[...]`` annotation (or of ``Literal[...] | None``), else None."""
    if typing.get_origin(hint) is typing.Literal:
        return typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        for arg in typing.get_args(hint):
            if typing.get_origin(arg) is typing.Literal:
                return typing.get_args(arg)
    return None


@functools.cache
def field_hints(cls) -> dict[str, object]:
    """The resolved annotation of every field of the dataclass ``cls``."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def check_field(field: dataclasses.Field, hint, value) -> None:
    """Check one field's value against its annotation and its :func:`setting` range."""
    name, limits = field.name, field.metadata
    if value is None and type(None) in typing.get_args(hint):
        return
    options = choices(hint)
    if options is not None:
        check_choice(name, value, options)
    elif hint is bool:
        check_bool(name, value)
    elif hint is int and "minimum" in limits:
        check_int(name, value, minimum=limits["minimum"])
    elif hint is float and ("low" in limits or "high" in limits):
        check_number(name, value, low=limits.get("low", -math.inf), high=limits.get("high", math.inf))


def check_dataclass(instance) -> None:
    """Check every field of a config dataclass, in field order (see :func:`check_field`)."""
    hints = field_hints(type(instance))
    for field in dataclasses.fields(instance):
        check_field(field, hints[field.name], getattr(instance, field.name))

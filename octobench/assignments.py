"""``FIELD=VALUE`` text to Python values: the one reading of every ``--set`` (docs/cli.md).

A value is read by one rule set, in order (:func:`parse_value`):

1. JSON: ``19``, ``1e-4``, ``true``, ``null``, ``"x"``, ``[64, 64]``, ``{"a": 1}``;
2. else a Python literal: ``True``, ``None``, ``(0.0245, 0.049)`` (a tuple), ``'x'``;
3. else the text itself, a string: ``tanh``.

``octobench sweep`` takes several values, ``FIELD=V1,V2``: commas outside brackets and
parentheses separate them (:func:`split_values`), and each is read as above.
"""

from __future__ import annotations

import ast
import json
from collections.abc import Iterable

_OPENING, _CLOSING = "[({", "])}"


def parse_value(text: str) -> object:
    """One value string -> a Python value: JSON, else a Python literal, else the string."""
    try:
        return json.loads(text)
    except ValueError:
        pass
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return text


def split_assignment(item: str, form: str = "FIELD=VALUE") -> tuple[str, str]:
    """``"n_food=19"`` -> ``("n_food", "19")``; ValueError naming the expected ``form``."""
    name, sep, text = item.partition("=")
    if not sep or not name.strip() or not text.strip():
        raise ValueError(f"--set {item!r} is invalid: expected {form}")
    return name.strip(), text.strip()


def split_values(text: str) -> list[str]:
    """``1,[64,64],(1, 2),x`` -> ``["1", "[64,64]", "(1, 2)", "x"]``: commas outside brackets and
    parentheses separate values."""
    values, depth, current = [], 0, ""
    for char in text:
        depth += (char in _OPENING) - (char in _CLOSING)
        if char == "," and depth == 0:
            values.append(current.strip())
            current = ""
        else:
            current += char
    return [*values, current.strip()]


def parse_assignments(items: Iterable[str]) -> dict[str, object]:
    """``["n_food=19", "reflex=true"]`` -> ``{"n_food": 19, "reflex": True}`` (one value each)."""
    out: dict[str, object] = {}
    for item in items:
        name, text = split_assignment(item)
        out[name] = parse_value(text)
    return out

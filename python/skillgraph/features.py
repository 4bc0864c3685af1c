"""Feature vectors in the forms the command line and the service take: a positional sequence in
the family's paper order (``[1, 6]``, ``("fixed", 6)``), a mapping by feature name
(``{"boundary": "fixed", "length": 6}``) or the command line's text (``"fixed,6"``,
``"d_ref=0.4,r_perc=3,v_max=1,v_min=0"``). Errors are ``ValueError``s that start with the field."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Union

Value = Union[float, int, str]
Features = Union[str, Sequence[Value], Mapping[str, Value]]


def parse_text(text: str) -> Sequence[Value] | Mapping[str, Value]:
    """``a,b,…`` positionally, or ``name=value,…`` by name."""
    items = [part.strip() for part in text.split(",") if part.strip()]
    if any("=" in item for item in items):
        named: dict[str, Value] = {}
        for item in items:
            key, _, value = item.partition("=")
            named[key.strip()] = value.strip()
        return named
    return items


def ordered(value: Features, names: Sequence[str], field: str) -> list[Value]:
    """The values of ``value`` in the order of ``names``; ``field`` prefixes error messages."""
    if isinstance(value, str):
        value = parse_text(value)
    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in names]
        if unknown:
            raise ValueError(
                f"{field}.{unknown[0]}: unknown feature (expected {', '.join(names)})"
            )
        missing = [n for n in names if n not in value]
        if missing:
            raise ValueError(f"{field}.{missing[0]}: missing (expected {', '.join(names)})")
        return [value[n] for n in names]
    if not isinstance(value, Sequence):
        raise ValueError(
            f"{field}: expected a sequence or a mapping by name ({', '.join(names)}), "
            f"got {type(value).__name__}"
        )
    values = list(value)
    if len(values) != len(names):
        raise ValueError(
            f"{field}: expected {len(names)} values ({', '.join(names)}), got {len(values)}"
        )
    return values


def numbers(values: Sequence[Value], names: Sequence[str], field: str) -> list[float]:
    """``values`` as floats (numbers written as text included)."""
    out = []
    for name, v in zip(names, values):
        try:
            out.append(float(v))
        except (TypeError, ValueError):
            raise ValueError(f"{field}.{name}: must be a number, got {v!r}") from None
    return out


def environment_values(values: Sequence[Value]) -> list[float | str]:
    """Environment values for the simulator: numbers as floats, boundary names kept as text."""
    out: list[float | str] = []
    for v in values:
        if isinstance(v, str):
            try:
                out.append(float(v))
            except ValueError:
                out.append(v)
        else:
            out.append(float(v))
    return out

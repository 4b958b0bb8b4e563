"""One check every config dataclass shares: unknown keys are rejected, by name."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import fields


def reject_unknown_keys(
    cls: type, keys: Iterable[str], what: str, error: type[Exception] = TypeError
) -> None:
    """Raise ``error`` naming every key that is not a field of the dataclass ``cls``.

    Example:
        >>> from dataclasses import dataclass
        >>> @dataclass
        ... class C:
        ...     rate_hz: float = 1.0
        >>> reject_unknown_keys(C, ["rate"], "C field")
        Traceback (most recent call last):
        TypeError: unknown C field(s): rate; known: rate_hz
    """
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(keys) - known)
    if unknown:
        raise error(f"unknown {what}(s): {', '.join(unknown)}; known: {', '.join(sorted(known))}")


__all__ = ["reject_unknown_keys"]

"""Tests of envcomplex.config.reject_unknown_keys, shared by every config dataclass."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from envcomplex.config import reject_unknown_keys


@dataclass
class Rates:
    rate_hz: float = 1.0
    window_s: float = 4.0


def test_known_keys_pass() -> None:
    reject_unknown_keys(Rates, ["rate_hz", "window_s"], "Rates field")


def test_unknown_keys_are_all_named_with_the_known_ones() -> None:
    with pytest.raises(
        TypeError, match=r"unknown Rates field\(s\): rate, windows; known: rate_hz, window_s"
    ):
        reject_unknown_keys(Rates, ["windows", "rate_hz", "rate"], "Rates field")


def test_the_error_type_is_the_callers() -> None:
    with pytest.raises(ValueError, match="unknown key"):
        reject_unknown_keys(Rates, {"x": 1}, "key", ValueError)

"""What every command shares: how bad input ends it.

A command given bad input prints one ``error: ...`` line naming the option, file or value,
and exits with status 2; it never prints a traceback. These make it so:

- :class:`ArgumentParser`, argparse's parser whose mistakes (an unknown option, a value of
  the wrong type, a missing argument) are that one line, and whose ``--help`` shows defaults;
- :func:`at_least` and :func:`positive`, argparse types that refuse a number out of range;
- :class:`UsageError`, raised by a command's own checks on its input;
  :func:`make_out_dir` and :func:`check_env_id` raise one for an output folder that cannot
  be made and for an env id gymnasium does not know;
- :func:`run`, which runs a command's ``main`` and turns a :class:`UsageError` into the line.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn


class UsageError(ValueError):
    """Bad input to a command: a value on its command line, a file or folder it was given."""


class _DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's defaults in ``--help``, leaving out the empty ones (None, False, ())."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default in (None, False, (), []):
            return action.help
        return super()._get_help_string(action)


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one ``error: ...`` line and exit 2.

    ``--help`` shows each option's default that is not empty, unless another
    ``formatter_class`` is given.
    Subcommands made with ``add_subparsers`` are of this class too.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _DefaultsHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {message} (see --help)\n")


def _number(text: str, kind: type) -> Any:
    try:
        return kind(text)
    except ValueError:
        wanted = "an integer" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"not {wanted}: {text!r}") from None


def at_least(minimum: float, kind: type = int) -> Callable[[str], Any]:
    """An argparse ``type`` for a number of ``kind`` no less than ``minimum``: ``--rounds 0``
    with ``type=at_least(1)`` is ``error: argument --rounds: must be >= 1, got 0``."""

    def parse(text: str) -> Any:
        value = _number(text, kind)
        if not value >= minimum:  # also NaN
            raise argparse.ArgumentTypeError(f"must be >= {minimum:g}, got {text}")
        return value

    parse.__name__ = kind.__name__
    return parse


def positive(text: str) -> float:
    """An argparse ``type`` for a float above zero (a duration, a size, a rate)."""
    value = _number(text, float)
    if not value > 0:  # also NaN
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def run(main: Callable[[Any], Any], argv: Sequence[str] | None = None) -> int:
    """Run a command's ``main(argv)``: the status it returns where that is an int (anything
    else is success, 0), or 2 after one ``error:`` line for a :class:`UsageError`."""
    try:
        status = main(argv)
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return status if isinstance(status, int) else 0


def make_out_dir(path: Path, option: str = "--out") -> Path:
    """Make the output folder ``path`` (and its parents); a :class:`UsageError` naming
    ``option`` where it cannot be made, e.g. a file is in the way or the place is read-only."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"{option} {path}: cannot make this folder ({e.strerror})") from None
    return path


def check_env_id(env_id: str, option: str = "--env") -> None:
    """A :class:`UsageError` naming ``option`` where ``env_id`` is not a registered gymnasium
    id. highway-env's ids are registered here; ours (``ComplexityHighway-v0``, ...) are
    listed where the caller imported ``envs``."""
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers highway-env's ids)

    if env_id not in gym.registry:
        ours = sorted(k for k in gym.registry if k.startswith("Complexity"))
        raise UsageError(
            f"{option} {env_id!r} is not a registered gymnasium id; "
            + (f"ours: {', '.join(ours)}; " if ours else "")
            + "highway-env's: highway-fast-v0, merge-v0, roundabout-v0, ..."
        )


__all__ = [
    "ArgumentParser",
    "UsageError",
    "at_least",
    "check_env_id",
    "make_out_dir",
    "positive",
    "run",
]

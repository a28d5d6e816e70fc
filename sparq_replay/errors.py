"""The tool's own errors: what a user can put right (a config, a log, a policy, a plan, a value given, a folder's
state). The command line prints one of them as one line and exits 2; anything else that escapes a command
(``ValueError``, ``KeyError``, ...) is a bug, and shows its traceback (``cli/app.py``).

Each wing names its own error after what went wrong (``ConfigError``, ``LogError``, ``FrontierError``, ...), each a
:class:`SparqError`. A message names a setting in backticks (```spending` must be one of ...``), or the error
carries the one setting it is about (``setting="spending"``): the library speaks of the setting and the command
line of its flag (``--spending``), each where it prints (:meth:`SparqError.worded`).

Every :class:`SparqError` is a ``ValueError`` too, so that a caller's ``except ValueError`` around the library keeps
working; the command line tells them apart by type, never by that.
"""

from __future__ import annotations

import re
from collections.abc import Callable


class SparqError(ValueError):
    """An error the user can put right; ``setting``: the one setting it is about, if any."""

    def __init__(self, message: str, *, setting: str | None = None) -> None:
        super().__init__(message)
        self.message, self.setting = message, setting

    def __reduce__(self) -> tuple:  # a worker's error reaches the parent whole, whatever its class's __init__ takes
        return _rebuilt, (type(self), self.args, self.__dict__)

    def __str__(self) -> str:
        return f"{self.setting}: {self.message}" if self.setting else self.message

    def worded(self, flag_of: Callable[[str], str]) -> str:
        """The message with each setting it names (its own ``setting``, and every name in backticks) written as
        ``flag_of`` names it: the command line's flag for it."""
        text = re.sub(r"`([a-z][a-z0-9_]*)`", lambda m: flag_of(m.group(1)), self.message)
        return f"{flag_of(self.setting)}: {text}" if self.setting else text


class InputError(SparqError):
    """A value given to the library that it cannot take (out of range, unknown, or inconsistent with another)."""


def _rebuilt(cls: type[SparqError], args: tuple, state: dict) -> SparqError:
    err = cls.__new__(cls)
    err.args = args
    err.__dict__.update(state)
    return err


def flag(setting: str) -> str:
    """The command line's flag for a library setting: ``max_seeds`` is ``--max-seeds``."""
    return "--" + setting.replace("_", "-")

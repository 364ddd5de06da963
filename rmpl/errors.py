"""Bad input: one line naming the setting, exit code 2. A leaf module (imports nothing of rmpl),
so that every layer can raise :class:`UsageError` without importing the entry points."""

from __future__ import annotations

import sys


class UsageError(Exception):
    """Bad input: the message is one line naming the setting and the allowed values."""


def fail(msg: str) -> None:
    """Print ``error: msg`` on stderr and exit with code 2."""
    print(f"error: {msg}", file=sys.stderr)
    raise SystemExit(2)


__all__ = ["UsageError", "fail"]

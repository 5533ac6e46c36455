"""What every plan-survey subcommand parses the same way: a one-line usage error (exit 2),
``--link-timeout S`` and comma-separated vehicle URLs. In io (not cli.py) so that the
``upload`` subcommand, which lives in io, shares it with the main command."""
from __future__ import annotations

import argparse
import math
import sys
from typing import Optional

from ..errors import InputError


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit code 2."""

    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: {message} (see --help)\n")
        raise SystemExit(2)


def link_timeout_s(text: Optional[str]) -> Optional[float]:
    """--link-timeout S: a finite number of seconds > 0 (None: the size-derived default)."""
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise InputError("--link-timeout", f"expected seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise InputError("--link-timeout", f"must be a finite number of seconds > 0, "
                                           f"got {text}")
    return value


def vehicle_urls(text: str, flag: str) -> list[str]:
    """Comma-separated pymavlink URLs (``flag`` names the option in errors)."""
    urls = [u.strip() for u in text.split(",")]
    if not all(urls):
        raise InputError(flag, f"empty URL in '{text}'")
    return urls

"""Command-line checks every command shares: a parser whose errors are one line, and ``type=``
functions that refuse a bad value while the command line is read, before anything starts.

A refused value reads like argparse's own errors (``retrace demo: error: argument --speed:
…``), exit status 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from retrace.bus.keys import check_chunk


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser, but an error is one line on stderr (no usage block); exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def finite_float(text: str) -> float:
    """A float that is neither NaN nor infinite."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    """A finite float > 0."""
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be greater than 0")
    return value


def non_negative_float(text: str) -> float:
    """A finite float ≥ 0."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must not be negative")
    return value


def float_up_to(high: float, unit: str = "") -> Callable[[str], float]:
    """A ``type=`` for a finite float in (0, high]."""
    def check(text: str) -> float:
        value = finite_float(text)
        if not 0 < value <= high:
            raise argparse.ArgumentTypeError(f"{text!r} is not in (0, {high:g}]{' ' + unit if unit else ''}")
        return value

    check.__name__ = f"float_up_to_{high:g}"
    return check


def float_in(low: float, high: float, unit: str = "") -> Callable[[str], float]:
    """A ``type=`` for a finite float in [low, high]."""
    def check(text: str) -> float:
        value = finite_float(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text!r} is not in [{low:g}, {high:g}]{' ' + unit if unit else ''}")
        return value

    check.__name__ = f"float_in_{low:g}_{high:g}"
    return check


def positive_int(text: str) -> int:
    """An integer > 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be greater than 0")
    return value


def port_number(text: str) -> int:
    """A TCP/UDP port, 1 to 65535."""
    value = positive_int(text)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port (1 to 65535)")
    return value


def int_in(low: int, high: int) -> Callable[[str], int]:
    """A ``type=`` for an integer in [low, high]."""
    def check(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text!r} is not in [{low}, {high}]")
        return value

    check.__name__ = f"int_in_{low}_{high}"
    return check


def non_negative_int(text: str) -> int:
    """An integer ≥ 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must not be negative")
    return value


def output_path(text: str) -> Path:
    """A file to create: its folder must exist already (a typo must not grow a new tree of
    folders), and it must not be a folder itself."""
    path = Path(text)
    parent = path.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: folder {parent} does not exist")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder, not a file")
    return path


def output_folder(text: str) -> Path:
    """A folder to create or to use: its parent must exist, and it must not be a file."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: folder {path.parent} does not exist")
    return path


def key_expression(text: str) -> str:
    """A Zenoh key expression (``odom``, ``camera/*``, ``retrace/jackal/**``): no empty chunk, no
    leading or trailing slash, wildcards only as whole chunks."""
    import zenoh  # here, so that commands without a bus do not load it

    try:
        zenoh.KeyExpr(text)
    except zenoh.ZError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a key expression (chunks separated by single '/', * and ** as whole chunks)"
        ) from None
    return text


def namespace(text: str) -> str:
    """A robot namespace or instance name: one Zenoh key chunk (lowercase letters, digits, ``_.-``)."""
    try:
        return check_chunk(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None

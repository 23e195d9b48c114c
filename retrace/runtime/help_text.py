"""``--help`` in plain words: module docstrings (written for the code's readers, with Sphinx roles
and literals) become argparse descriptions without the markup."""

from __future__ import annotations

import re

#: ``:class:`~retrace.sim.robot.SimulatedRobot``` and the like: a role around a (dotted) name.
_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")
_LITERAL = re.compile(r"``(.+?)``", re.DOTALL)


def _role_name(match: re.Match[str]) -> str:
    text = match.group(1)
    return text.rsplit(".", 1)[-1] if re.fullmatch(r"[\w.]+", text) else text


def plain(doc: str | None) -> str:
    """``doc`` without roles (their last dotted name stays) and without double-backtick quoting."""
    return _LITERAL.sub(r"\1", _ROLE.sub(_role_name, doc or ""))

"""Texts that stand alone: every "§" the code cites resolves to a section of a document in the
repository's docs/, and every command's --help is plain words (no Sphinx markup) citing only
documents that exist."""

from __future__ import annotations

import importlib
import re
import subprocess

import pytest

from retrace.cli.main import COMMANDS
from tests.conftest import ROOT

DOCS = ROOT / "docs"
CITED = re.compile(r"docs/([\w-]+\.md)")
SECTION = re.compile(r"§(\d+(?:\.\d+)*)")
MARKUP = re.compile(r"``|:(class|func|mod|meth|data|attr):`")


def sections(doc: str) -> set[str]:
    """The section numbers a docs/ note has (from its headings: '## 7.', '### 7.5 …')."""
    return set(re.findall(r"^#+\s+(\d+(?:\.\d+)*)\.?\s", (DOCS / doc).read_text(), flags=re.MULTILINE))


def tracked_texts() -> list[str]:
    out = subprocess.run(["git", "ls-files", "retrace", "tests", "benchmarks", "examples", "pyproject.toml",
                          "README.md", "docs"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    return [p for p in out if p.endswith((".py", ".toml", ".md")) and not p.startswith("tests/data/")
            and p not in {f"docs/{d.name}" for d in DOCS.glob("*.md")}]


def citations(text: str) -> list[tuple[str | None, str]]:
    """(document, section) of every "§N" in ``text``: the document named just before it (within a
    line), else the only docs/ note the text names (None when it names none or several)."""
    named = sorted(set(CITED.findall(text)))
    out = []
    for m in SECTION.finditer(text):
        before = text[text.rfind("\n", 0, m.start()) + 1:m.start()]
        near = CITED.findall(before)
        out.append((near[-1] if near else (named[0] if len(named) == 1 else None), m.group(1)))
    return out


def test_every_cited_section_exists_in_docs():
    problems = []
    for path in tracked_texts():
        text = (ROOT / path).read_text(errors="replace")
        for doc in set(CITED.findall(text)):
            if not (DOCS / doc).exists():
                problems.append(f"{path}: cites docs/{doc}, which is not in the repository")
        for doc, section in citations(text):
            if doc is None:
                problems.append(f"{path}: §{section} does not say which document")
            elif (DOCS / doc).exists() and section not in sections(doc):
                problems.append(f"{path}: docs/{doc} has no §{section}")
    assert problems == []


def test_no_citation_of_a_document_outside_the_repository():
    outside = re.compile(r"(?<![\w/.-])(?:reference/)?(zenoh-mcap|jackal-rosserial|metrics|visual-planner|"
                         r"ssmr-model-and-sim|design|paper)\.md")
    problems = []
    for path in tracked_texts():
        for line_no, line in enumerate((ROOT / path).read_text(errors="replace").splitlines(), 1):
            if outside.search(line.replace("](", " ")) and "docs/" not in line:
                problems.append(f"{path}:{line_no}: {line.strip()}")
    assert problems == []


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_is_plain_words(command):
    parser = importlib.import_module(COMMANDS[command][0]).build_parser()
    text = parser.format_help()
    assert not MARKUP.search(text), f"retrace {command} --help shows markup: {MARKUP.search(text).group(0)!r}"
    for doc, section in citations(text):
        assert doc is not None and section in sections(doc), f"retrace {command} --help cites §{section} of {doc}"

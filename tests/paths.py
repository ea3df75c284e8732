"""Where the tests find the repository's files, wherever in tests/ a test module lives."""

from __future__ import annotations

from pathlib import Path

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
SRC = ROOT / "src"
EXAMPLES = ROOT / "examples"
DOCS = ROOT / "docs"
DATA = TESTS / "data"
REFERENCE = TESTS / "reference"

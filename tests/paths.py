"""Where the tests find the project and their data, whichever folder a test file is in."""

from __future__ import annotations

from pathlib import Path

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
DATA = TESTS / "data"
EXAMPLES = TESTS / "examples"

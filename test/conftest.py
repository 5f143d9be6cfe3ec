"""Project-wide test fixtures.

Direction tables are cached in one temporary folder per test session, so
tests never read or write the user's cache but build each table only once.
"""

import os
import tempfile

_CACHE = tempfile.mkdtemp(prefix="meteorot-test-cache-")
os.environ.setdefault("METEOROT_CACHE", _CACHE)

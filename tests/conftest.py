"""Test configuration shared by every folder of tests/.

The tests mirror the packages of src/fossph (tests/operators/, tests/stepping/, tests/reference/,
tests/io/, tests/app/, tests/parallel/, tests/shapes/, tests/validate/; the convergence and
validation tests of the paper's cases stay at the top). The folders have no ``__init__.py``:
test module names are unique, and pytest's default import mode puts each test's own folder on
``sys.path`` (so ``from test_cli import ...`` works within tests/app/). Importing this file puts
tests/ there too, so ``from helpers import ...`` works from every folder.
"""

import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent
if str(TESTS) not in sys.path:
    sys.path.insert(0, str(TESTS))

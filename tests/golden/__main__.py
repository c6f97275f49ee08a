"""``python -m tests.golden [--write]``: compare with, or rewrite, the golden histories."""

import sys

from . import main

sys.exit(main())

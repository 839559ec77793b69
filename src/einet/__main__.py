"""`python -m einet ...` (and `torchrun ... -m einet train ...`) run the `einet` command."""

import sys

from .cli import main

sys.exit(main())

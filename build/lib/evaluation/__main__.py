"""`python -m evaluation ...` is the `sh-gym` command line."""

import sys

from evaluation.cli import main

sys.exit(main())

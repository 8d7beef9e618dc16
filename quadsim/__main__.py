"""``python -m quadsim``: the same command line as ``quadsim``."""

import sys

from quadsim.orchestrator.cli import main

if __name__ == "__main__":
    sys.exit(main())

"""`python -m tactopt.cli`: the console entry point."""

import sys

from tactopt.cli import main

if __name__ == "__main__":
    sys.exit(main())

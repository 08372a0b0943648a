"""``python -m terramech``: the command line."""

import sys

from terramech.cli import main

if __name__ == "__main__":
    sys.exit(main())

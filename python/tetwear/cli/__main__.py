"""`python -m tetwear.cli`: the same command as the `tetwear` console script."""
import sys

from tetwear.cli import main

if __name__ == "__main__":
    sys.exit(main())

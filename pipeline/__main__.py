"""`python -m pipeline` runs the same CLI as the `bestiary` console script."""

import sys

from pipeline.cli import main

sys.exit(main())

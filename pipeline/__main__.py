"""`python -m bestiary` runs the same CLI as the `bestiary` console script."""

import sys

from bestiary.cli import main

sys.exit(main())

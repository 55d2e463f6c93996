"""`python -m altar.cli` is the `altar` command."""

import sys

from altar.cli import main

sys.exit(main())

"""`python -m dist_tlc SUBCOMMAND ...` is `dist-tlc SUBCOMMAND ...`."""
import sys

from .commands.cli import main

sys.exit(main())

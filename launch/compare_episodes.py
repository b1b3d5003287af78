#!/usr/bin/env python
"""`python launch/compare_episodes.py ...` is `dist-tlc compare ...` (dist_tlc/commands/compare.py)."""
import sys

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

from dist_tlc.commands.compare import main

if __name__ == "__main__":
    sys.exit(main())

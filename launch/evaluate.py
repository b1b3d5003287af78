#!/usr/bin/env python
"""`python launch/evaluate.py ...` is `dist-tlc evaluate ...` (dist_tlc/commands/evaluate.py), for a checkout without installing."""
import sys

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

from dist_tlc.commands.evaluate import main

if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python
"""`python launch/soak.py ...` is `dist-tlc soak ...` (dist_tlc/commands/soak.py), for a checkout without installing."""
import sys

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

from dist_tlc.commands.soak import main

if __name__ == "__main__":
    sys.exit(main())

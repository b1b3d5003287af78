#!/usr/bin/env python
"""`python launch/bench.py ...` is `dist-tlc bench ...` (dist_tlc/commands/bench.py), for a checkout without installing."""
import sys

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

from dist_tlc.commands.bench import main

if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python
"""`python launch/keys.py ...` is `dist-tlc keys ...` (dist_tlc/commands/keys.py), for a checkout without installing."""
import sys

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

from dist_tlc.commands.keys import main

if __name__ == "__main__":
    sys.exit(main())

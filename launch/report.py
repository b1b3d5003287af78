#!/usr/bin/env python
"""`python launch/report.py ...` is `dist-tlc report ...` (dist_tlc/commands/report.py), for a checkout without installing."""
import sys

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

from dist_tlc.commands.report import main

if __name__ == "__main__":
    sys.exit(main())

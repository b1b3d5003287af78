#!/usr/bin/env python
"""Where a network's delay is and what each controller does about it: dist_tlc.tools.diagnose."""
import sys

import _path  # noqa: F401

from dist_tlc.tools.diagnose import main

if __name__ == "__main__":
    sys.exit(main())

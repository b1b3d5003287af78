#!/usr/bin/env python
"""Same seed, same result across fresh processes, hash seeds and memory layouts: dist_tlc.tools.same_seed."""
import sys

import _path  # noqa: F401

from dist_tlc.tools.same_seed import main

if __name__ == "__main__":
    sys.exit(main())

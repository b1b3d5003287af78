"""Lets `python launch/<script>.py` work from a checkout without installing the package."""
import sys
from pathlib import Path

try:
    import dist_tlc  # noqa: F401
except ImportError:
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

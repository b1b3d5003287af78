import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))  # shared test helpers (tests/learning.py, tests/helpers.py)



def pytest_collection_modifyitems(config, items):
    """Modules with a `slow` test first, each module's tests kept together and in their order (a
    module fixture is built once per worker): with `pytest -n 2` the long end-to-end runs spread
    over both workers early and the quick modules fill in at the end, instead of one worker still
    running a 40-second test after the other has finished. DIST_TLC_TEST_ORDER=collected keeps
    pytest's own order."""
    import os
    if os.environ.get("DIST_TLC_TEST_ORDER") == "collected":
        return
    slow_modules = {item.module.__name__ for item in items if item.get_closest_marker("slow") is not None}
    items.sort(key=lambda item: item.module.__name__ not in slow_modules)  # stable: modules stay in order

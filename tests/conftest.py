import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))  # shared test helpers (tests/learning.py, tests/helpers.py)


def pytest_collection_modifyitems(config, items):
    """Files with end-to-end runs (marked slow) first, each file's tests kept together and in order:
    with `pytest -n 2` the two workers take the long runs while both are busy, and the suite ends on
    short tests on both instead of one worker finishing a 40-s run while the other idles. A file's
    tests stay together so that its module fixtures are set up once per worker."""
    slow_files = {item.path for item in items if item.get_closest_marker("slow") is not None}
    order = {id(item): i for i, item in enumerate(items)}
    items.sort(key=lambda item: (item.path not in slow_files, order[id(item)]))

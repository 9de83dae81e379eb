"""The soak tests are kept out of the default run: they take minutes. Run them with

    PYTHONPATH=$PWD python -m pytest -m soak tests/soak

(any ``-m`` expression naming ``soak`` selects them)."""

import pytest


def pytest_collection_modifyitems(config, items):
    if "soak" in (config.getoption("markexpr") or ""):
        return
    skip = pytest.mark.skip(reason="soak test (minutes): run with `python -m pytest -m soak tests/soak`")
    for item in items:
        if "soak" in item.keywords:
            item.add_marker(skip)

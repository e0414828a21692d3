from pathlib import Path

import pytest

from rthshil.model.scenario import Scenario, load_scenario

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def table1() -> Scenario:
    return load_scenario("kist-table1")


@pytest.fixture(scope="session")
def table1_reference(table1):
    from rthshil.model.reference import reference_solution

    return reference_solution(table1)


def pytest_configure(config):
    """The reference cache of the test run in a folder of its own (subprocesses inherit it)."""
    import os
    import tempfile

    os.environ.setdefault("RTHSHIL_CACHE_DIR", tempfile.mkdtemp(prefix="rthshil-test-cache-"))


def pytest_collection_modifyitems(config, items):
    """Every test under tests/realtime/ runs real UDP/CAN timing on the machine's clock: it carries
    the ``realtime`` marker (``-m "not realtime"`` leaves it out)."""
    folder = Path(__file__).parent / "realtime"
    for item in items:
        if folder in Path(item.fspath).parents:
            item.add_marker(pytest.mark.realtime)

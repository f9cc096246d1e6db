"""Test isolation for the whole tree (pytest loads this first).

Every test run gets a ROS domain nobody else on this machine uses (domain_coordinator
holds a lock on it while the run lasts), and discovery stays on localhost. Each test that
needs a different domain can ask for the ``ros_domain`` fixture.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Iterator

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture(autouse=True)
def ros_domain() -> Iterator[int]:
    """A private ROS_DOMAIN_ID for this test (in-process contexts and child processes)."""
    import domain_coordinator

    with domain_coordinator.domain_id() as domain:
        old = os.environ.get("ROS_DOMAIN_ID")
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        try:
            yield domain
        finally:
            if old is None:
                os.environ.pop("ROS_DOMAIN_ID", None)
            else:
                os.environ["ROS_DOMAIN_ID"] = old


#: The simulator is an optional extra (requirements-sim.in): in the lock where pybullet has
#: a wheel (3.11), opt-in elsewhere (3.12: RSC_WITH_SIM=1 make setup builds it).
SIMULATOR = importlib.util.find_spec("pybullet") is not None
SIMULATION_PACKAGES = ("rsc_sim_bridge", "rsc_experiments")
NO_SIMULATOR = "needs the simulator (pybullet), not installed for this Python: RSC_WITH_SIM=1 make setup"


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "simulator: a test outside rsc_sim_bridge and rsc_experiments whose input is simulated (pybullet); "
        "skipped where the simulator is not installed",
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if SIMULATOR:
        return
    skip = pytest.mark.skip(reason=NO_SIMULATOR)
    for item in items:
        if item.get_closest_marker("simulator") is not None:
            item.add_marker(skip)


#: The simulator's own tests and the harnesses' (which run it) need it whole: without it
#: they are not collected (their modules import it), and the report header says so.
collect_ignore = [] if SIMULATOR else [*(f"{p}/test" for p in SIMULATION_PACKAGES), "test/test_graph_closed_loop.py",
                                       "test/test_graph_lockstep_load.py", "test/test_graph_two_hosts.py"]


def pytest_report_header(config: pytest.Config) -> str | None:
    if SIMULATOR:
        return None
    return f"simulator not installed: {', '.join(collect_ignore)} not collected; 'simulator' tests skipped"

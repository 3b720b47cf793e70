import os

import numpy as np
import pytest

import lce_jump_env as L

JIT_DISABLED = os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0")


def pytest_collection_modifyitems(config, items):
    # With NUMBA_DISABLE_JIT=1 only the tests marked `nojit` (the fast subset) are meaningful.
    if JIT_DISABLED:
        skip = pytest.mark.skip(reason="needs compiled kernels (NUMBA_DISABLE_JIT=1 runs the nojit subset)")
        for item in items:
            if "nojit" not in item.keywords:
                item.add_marker(skip)


@pytest.fixture(scope="session")
def p47():
    return L.BalloonParams(I=0.47)


@pytest.fixture(scope="session")
def orbit47(p47):
    from lce_jump_env.analysis.orbits import find_periodic_orbit

    return find_periodic_orbit(p47, period=2)


@pytest.fixture(scope="session")
def ref50(p47):
    """State at t = 50 from the default start, at a tight tolerance."""
    return L.simulate(p47, 50.0, events_only=True, rtol=1e-13, atol=1e-13).final_state

"""One cache of compiled kernels filled by a run of every controller, shared by this folder's tests: a cold
build of the loop takes some 25 s, so each test that needs a filled cache copies this one."""

import pytest
from runs import run_in


@pytest.fixture(scope="session")
def two_runs(tmp_path_factory):
    """The run compiled by numba into a cache folder that did not exist, then the same run loading what the first
    wrote: ``(folder, compiled, loaded)``."""
    cache = tmp_path_factory.mktemp("native-cache") / "pneumanip"
    return cache, run_in(cache)[0], run_in(cache)[0]

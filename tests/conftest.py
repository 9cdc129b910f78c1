"""Session set-up shared by every test: the compiled kernels are loaded before the first test (compiled once per machine,
~10 s, into numba's cache), so servers and solver workers the tests start load them from the cache instead of compiling
under a test's timeout."""

import planner


def pytest_sessionstart(session):
    planner.warm_up()

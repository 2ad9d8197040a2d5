"""Fixtures shared by several test files."""

import os

# One thread per process, as the command line trains: `make test` runs one pytest-xdist worker per core, and
# workers (and the notebook kernels they start, which inherit this) with a thread per core each wait on one
# another. Measured on 2 cores: 5 min 15 s with torch's default threads, 4 min 1 s with one.
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest

import moirl_lite  # noqa: F401  (sets the numerics mode before any test module imports torch)


@pytest.fixture
def one_torch_thread():
    """One torch thread, as the command line runs (batch-1 forward passes are fastest so); the test suite's
    setting is restored afterwards."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def pytest_collection_modifyitems(config, items):
    """The notebooks first, the longest chapter first (`make test`): pytest-xdist hands them out before the
    unit tests, so no worker is left with a chapter to run after the others have finished."""
    notebooks = sorted((i for i in items if i.path.suffix == ".ipynb"), key=lambda i: i.path.name, reverse=True)
    items[:] = notebooks + [i for i in items if i.path.suffix != ".ipynb"]

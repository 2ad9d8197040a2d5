"""Fixtures shared by several test files."""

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

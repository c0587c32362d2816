"""Shared test set-up: floating-point errors raise, numba threads restored after each test."""

import numpy as np
import pytest

np.seterr(all="raise")


@pytest.fixture(autouse=True)
def _restore_threads():
    from luxel.config import get_threads, set_threads

    n = get_threads()
    yield
    set_threads(n)


@pytest.fixture(autouse=True)
def _forget_renderers():
    """Each test starts without the Renderers luxel.render kept for earlier tests' frames."""
    yield
    from luxel.rendering import forget

    forget()

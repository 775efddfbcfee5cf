"""Shared synthetic data for the synthetic family's tests (built once per session)."""

import pytest


@pytest.fixture(scope="session")
def synthetic_head():
    from hairgraph.nodes.synthetic import head

    return head(triangles=12000).head


@pytest.fixture(scope="session")
def small_groom(synthetic_head):
    from hairgraph.nodes.synthetic import groom

    return groom(synthetic_head, count=1500, points=60, length=220.0, waviness=3.0, seed=3)

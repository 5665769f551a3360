"""Fixtures: the real ferrogym server binary on a free loopback port, for the whole session."""
import pytest

import ferrogym


@pytest.fixture(scope="session")
def server():
    with ferrogym.LocalServer("--idle-timeout-s", "120") as s:
        yield s


@pytest.fixture(scope="session")
def address(server):
    return server.address


@pytest.fixture()
def client(address):
    with ferrogym.Client(address) as c:
        yield c

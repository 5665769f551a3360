"""Fixtures: the real ferrogym server binary on a free loopback port, for the whole session, and
a self-signed TLS certificate for servers that serve TLS."""
import shutil
import subprocess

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


@pytest.fixture()
def tls_files(tmp_path):
    """(cert.pem, key.pem): a one-day self-signed certificate for localhost and 127.0.0.1."""
    if shutil.which("openssl") is None:
        pytest.skip("openssl not installed")
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-subj", "/CN=localhost",
                    "-addext", "subjectAltName=DNS:localhost,IP:127.0.0.1", "-keyout", str(key), "-out", str(cert)],
                   check=True, capture_output=True)
    return cert, key

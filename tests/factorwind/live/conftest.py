import os
import socket

import pytest


@pytest.fixture(scope="session", autouse=True)
def _dialect_cache(tmp_path_factory):
    """Compile factorwind's MAVLink dialect into the test session's folder, not the user's cache."""
    if "FACTORWIND_CACHE" not in os.environ:
        os.environ["FACTORWIND_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]

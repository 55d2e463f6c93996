"""The dashboard cannot be driven from another web page or, by default, from the network."""

from __future__ import annotations

import subprocess
import sys

from altar.dashboard.app import same_origin


def test_websocket_origin_must_be_the_page_itself():
    assert same_origin("http://127.0.0.1:8080", "127.0.0.1:8080")
    assert same_origin(None, "127.0.0.1:8080")  # not a browser
    assert not same_origin("http://evil.example", "127.0.0.1:8080")
    assert not same_origin("http://127.0.0.1:9999", "127.0.0.1:8080")
    assert not same_origin("null", "127.0.0.1:8080")


def test_non_loopback_listen_needs_insecure():
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "altar",
            "dashboard",
            "--robot",
            "127.0.0.1:7310",
            "--listen",
            "0.0.0.0:0",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "no login" in r.stderr

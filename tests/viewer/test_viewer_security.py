"""The 3-D view stays on this machine and serves nobody without the run's secret token."""

from __future__ import annotations

import asyncio
import ipaddress
import os
from pathlib import Path
from urllib.error import HTTPError
from urllib.parse import urlsplit
from urllib.request import urlopen

import pytest
from tornado.httpclient import HTTPClientError
from tornado.websocket import websocket_connect

from teachbot.viewer.server import start_server

LISTEN_STATE = "0A"


def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:[") : -1])
    return inodes


def _address(hex_address: str) -> str:
    raw = bytes.fromhex(hex_address)
    if len(raw) == 4:
        return str(ipaddress.IPv4Address(raw[::-1]))
    # /proc/net/tcp6 prints the address as four host-order 32-bit words.
    words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
    return str(ipaddress.IPv6Address(words))


def listening_addresses(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every TCP socket process ``pid`` listens on, from /proc/net."""
    inodes = _socket_inodes(pid)
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if state == LISTEN_STATE and inode in inodes:
                host, port = local.split(":")
                found.append((_address(host), int(port, 16)))
    return found


@pytest.fixture
def server():
    if not Path("/proc/net/tcp").exists():
        pytest.skip("needs Linux /proc/net")
    started = start_server()
    yield started
    started.stop()


def test_every_listener_is_on_localhost(server):
    addresses = listening_addresses(server.pid)
    assert len(addresses) == 2, addresses  # the web server and the zmq socket
    assert {host for host, _ in addresses} == {"127.0.0.1"}, addresses
    web_port = urlsplit(server.web_url).port
    assert web_port in {port for _, port in addresses}
    assert urlsplit(server.web_url).hostname == "127.0.0.1"


def _status(url: str) -> int:
    try:
        with urlopen(url, timeout=10) as response:
            return response.status
    except HTTPError as exc:
        return exc.code


def test_the_page_needs_the_token(server):
    parts = urlsplit(server.web_url)
    token = parts.path.split("/")[1]
    assert len(token) >= 24
    base = f"{parts.scheme}://{parts.netloc}"
    assert _status(server.web_url) == 200
    assert _status(server.web_url + "main.min.js") == 200
    assert _status(f"{base}/static/") == 404  # meshcat's own, untokened page is gone
    assert _status(f"{base}/static/main.min.js") == 404
    assert _status(f"{base}/{token[:-1]}x/static/") == 403
    with urlopen(server.web_url, timeout=10) as response:
        page = response.read().decode()
    assert f"/{token}/websocket" in page


def _websocket(url: str) -> bytes | None:
    async def talk():
        connection = await websocket_connect(url, connect_timeout=10)
        try:
            return await asyncio.wait_for(connection.read_message(), 10)
        finally:
            connection.close()

    return asyncio.run(talk())


def test_the_websocket_needs_the_token(server):
    parts = urlsplit(server.web_url)
    token = parts.path.split("/")[1]
    base = f"ws://{parts.netloc}"
    for refused, code in ((f"{base}/", 404), (f"{base}/{token[::-1]}/websocket", 403)):
        with pytest.raises(HTTPClientError) as info:
            _websocket(refused)
        assert info.value.code == code

    # With the token the socket opens (meshcat sends the scene it has, possibly nothing).
    async def opens():
        connection = await websocket_connect(f"{base}/{token}/websocket", connect_timeout=10)
        connection.close()
        return True

    assert asyncio.run(opens())


def _view(capsys, *args: str) -> tuple[int, str]:
    from teachbot.cli import main

    try:
        main(["view", *args])
        code = 0
    except SystemExit as ended:
        code = ended.code
    return code, capsys.readouterr().err


def test_listen_must_be_an_address(capsys):
    code, stderr = _view(capsys, "--listen", "not-an-ip", "x.json")
    assert code == 2
    assert "--listen expects an IP address" in stderr and len(stderr.strip().splitlines()) == 1


def test_listen_elsewhere_warns_and_binds_there(tmp_path, capsys):
    scene = Path(__file__).resolve().parents[2] / "examples" / "cylinder_on_box.json"
    out = tmp_path / "view.html"
    code, stderr = _view(capsys, str(scene), "--listen", "127.0.0.2", "--html", str(out))
    assert code == 0, stderr
    assert "warning: the 3-D view listens on 127.0.0.2" in stderr
    assert out.stat().st_size > 0

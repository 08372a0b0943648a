"""The web replay serves its own page on loopback only, to its user only.

The server is MuJoCo's web viewer (``mujoco.studio``) behind
``terramech.viz.replay``'s checks: a foreign ``Host`` (DNS rebinding) gets
421, a foreign ``Origin`` or a missing token gets 403, and no response
carries ``Access-Control-Allow-Origin``. The same-origin page, its files,
``/model`` and the WebSockets still work. A busy ``--port`` is one line,
exit status 2, at once.
"""

from __future__ import annotations

import http.client
import json
import os
import socket
import time
import urllib.parse

import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from terramech.viz.recording import load_recording
from terramech.viz.replay import LOOPBACK, Replay

pytestmark = pytest.mark.gl  # starts MuJoCo's web viewer (its headless UI)

#: Every response seen by these tests, to check for wildcard CORS at the end.
SEEN: list[tuple[str, list[tuple[str, str]]]] = []


@pytest.fixture(scope="module")
def server(results):
    """(replay, port, token, cookie header) of a web replay, not playing."""
    with Replay(load_recording(results), web=True) as replay:
        address = urllib.parse.urlsplit(replay.address)
        token = urllib.parse.parse_qs(address.query)["token"][0]
        port = address.port
        yield replay, port, token, f"terramech_replay_{port}={token}"


def _get(port, path, headers=None):
    """GET ``path`` with these headers (Host included): (status, headers, body)."""
    conn = http.client.HTTPConnection(LOOPBACK, port, timeout=30)
    try:
        conn.request(
            "GET", path, headers={"Host": f"{LOOPBACK}:{port}", **(headers or {})}
        )
        response = conn.getresponse()
        body = response.read()
        SEEN.append((path, response.getheaders()))
        return response.status, response.headers, body
    finally:
        conn.close()


def _ws(port, path, origin, cookie=None):
    headers = {"Cookie": cookie} if cookie else None
    return connect(
        f"ws://{LOOPBACK}:{port}{path}",
        origin=origin,
        additional_headers=headers,
        open_timeout=30,
    )


def _refused_upgrade(port, path, origin, cookie=None) -> int:
    """The status of a refused WebSocket upgrade (fails if it is accepted)."""
    with pytest.raises(InvalidStatus) as refused, _ws(port, path, origin, cookie):
        pass
    response = refused.value.response
    SEEN.append((path, list(response.headers.raw_items())))
    return response.status_code


# --------------------------------------------------------------------------
# Refused.


@pytest.mark.parametrize(
    "host",
    [
        "evil.example:{port}",
        "evil.example",
        "127.0.0.1:1",
        "localhost.evil.example:{port}",
    ],
)
def test_foreign_host_is_refused(server, host):
    # A DNS-rebinding page reaches 127.0.0.1 under its own name: the Host
    # header is the only thing that tells, so anything but this server's
    # own names is refused, even with the right token.
    _, port, token, cookie = server
    status, headers, body = _get(
        port, f"/?token={token}", {"Host": host.format(port=port), "Cookie": cookie}
    )
    assert status == 421
    assert b"<!doctype" not in body.lower() and len(body) < 200  # nothing served
    # A refusal carries none of the viewer's headers (no cookie, no CORS).
    assert headers.get("Set-Cookie") is None
    assert headers.get("Cross-Origin-Opener-Policy") is None


def test_missing_or_wrong_token_is_refused(server):
    # Other users of this machine reach 127.0.0.1 too: without the token
    # (address or cookie) nothing is served, not even the static files.
    _, port, token, _ = server
    for path in ("/", "/index.html", "/web_client.js", "/model", f"/?token={token}x"):
        status, _, body = _get(port, path)
        assert status == 403, path
        assert len(body) < 200, path
    status, _, _ = _get(port, "/model", {"Cookie": "terramech_replay_1=" + token})
    assert status == 403  # another port's cookie name is not this one


def test_cross_site_fetch_is_refused(server):
    # A page elsewhere that makes the browser fetch from this server sends
    # Sec-Fetch-Site cross-site (or same-site, from another local port).
    _, port, _, cookie = server
    for site in ("cross-site", "same-site"):
        status, _, _ = _get(port, "/model", {"Cookie": cookie, "Sec-Fetch-Site": site})
        assert status == 403, site
    foreign = {"Cookie": cookie, "Origin": "http://evil.example"}
    status, _, _ = _get(port, "/model", foreign)
    assert status == 403


@pytest.mark.parametrize("path", ["/ui", "/state", "/drop"])
def test_websocket_with_a_foreign_origin_is_refused(server, path):
    # Browsers send the page's Origin on every WebSocket upgrade and let any
    # page open one: a foreign page would drive the viewer. The token
    # cookie does not help it (a page on another local port is same-site,
    # so its upgrades carry the cookie): the Origin check refuses it.
    _, port, _, cookie = server
    for origin in (
        "http://evil.example",
        f"http://{LOOPBACK}:{port + 1}",
        f"http://localhost:{port}",  # the other name: a different origin here
        "null",
    ):
        assert _refused_upgrade(port, path, origin, cookie) == 403, origin
    # An upgrade without Origin is no browser's page; it is refused too.
    assert _refused_upgrade(port, path, None, cookie) == 403
    # A same-origin upgrade without the token is refused.
    assert _refused_upgrade(port, path, f"http://{LOOPBACK}:{port}") == 403


def test_dropped_models_are_refused(server):
    # Dropping a model onto MuJoCo's page loads it; a replay shows its run.
    _, port, _, cookie = server
    assert _refused_upgrade(port, "/drop", f"http://{LOOPBACK}:{port}", cookie) == 403


# --------------------------------------------------------------------------
# Served.


def test_the_page_its_files_and_model_are_served(server):
    replay, port, token, cookie = server
    # The printed address is a working URL, and it hands the page its cookie.
    status, headers, body = _get(port, f"/?token={token}")
    assert status == 200 and b"<!doctype html" in body[:200].lower()
    set_cookie = headers["Set-Cookie"]
    assert set_cookie.startswith(f"{cookie};")
    assert "HttpOnly" in set_cookie and "SameSite=Strict" in set_cookie
    # The page's own requests carry the cookie: same-origin fetches are served.
    same = {"Cookie": cookie, "Sec-Fetch-Site": "same-origin"}
    status, _, js = _get(port, "/web_client.js", same)
    assert status == 200 and len(js) > 10_000
    status, headers, model = _get(port, "/model", same)
    assert status == 200 and headers["Content-Type"] == "application/octet-stream"
    assert len(model) > 1000
    status, _, total = _get(port, "/model?total_bytes", same)
    assert status == 200 and json.loads(total) == {"total_bytes": len(model)}
    # Under the other name of this server, with its Origin: served too.
    local = {"Host": f"localhost:{port}", "Origin": f"http://localhost:{port}"}
    status, _, _ = _get(port, "/model", {**local, "Cookie": cookie})
    assert status == 200
    # Cross-origin isolation (the WASM's threads) needs one COOP, one COEP.
    _, headers, _ = _get(port, f"/?token={token}")
    assert headers.get_all("Cross-Origin-Opener-Policy") == ["same-origin"]
    assert headers.get_all("Cross-Origin-Embedder-Policy") == ["require-corp"]
    assert headers.get_all("Cross-Origin-Resource-Policy") == ["same-origin"]
    assert replay.address == f"http://{LOOPBACK}:{port}/?token={token}"


def test_same_origin_websockets_work(server):
    _, port, _, cookie = server
    origin = f"http://{LOOPBACK}:{port}"
    # /state: the server greets a new page with its roster line.
    with _ws(port, "/state?sid=test-state", origin, cookie) as ws:
        SEEN.append(("/state", list(ws.response.headers.raw_items())))
        assert ws.response.status_code == 101
        message = ws.recv(timeout=30)
        assert isinstance(message, bytes) or message.startswith(
            ("viewers=", "prefetch=")
        )
    # /ui: the upgrade is accepted (the UI handshake is the page's business).
    with _ws(port, "/ui?sid=test-ui", origin, cookie) as ws:
        SEEN.append(("/ui", list(ws.response.headers.raw_items())))
        assert ws.response.status_code == 101


def test_no_response_allows_every_origin(server):
    # mujoco's server sends Access-Control-Allow-Origin: * with the page, the
    # model and the upgrades: any site could read them. None may carry it.
    _get(server[1], f"/?token={server[2]}")
    assert len(SEEN) > 10  # the tests above ran and recorded their responses
    for path, headers in SEEN:
        names = {name.lower() for name, _ in headers}
        assert "access-control-allow-origin" not in names, path


def test_the_guard_is_removed_after_the_launch(server):
    # The patches are for the launch only: mujoco's module is left as it was.
    from mujoco.studio import web_viewer
    from mujoco.studio.web import web_server
    from websockets.asyncio.server import serve

    assert web_server.serve is serve
    assert web_server.bind_public_socket.__module__ == web_server.__name__
    assert web_viewer._print_url_banner.__module__ == web_viewer.__name__


# --------------------------------------------------------------------------
# A busy port.


@pytest.fixture
def busy_port():
    """A port something listens on (127.0.0.1)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((LOOPBACK, 0))
        sock.listen()
        yield sock.getsockname()[1]


def test_busy_port_is_one_line_exit_2(results, busy_port, capsys, monkeypatch):
    from terramech.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    start = time.monotonic()
    assert main(["replay", str(results), "--port", str(busy_port)]) == 2
    elapsed = time.monotonic() - start
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err  # one line, no traceback
    assert err.startswith(f"terramech: error: --port {busy_port} is already in use")
    assert "another port, or 0 for a free one" in err
    assert elapsed < 10.0  # checked before the viewer starts (was 32 s)


def test_port_taken_during_the_launch_is_the_same_error(
    results, busy_port, monkeypatch
):
    # Should the port be taken between the check and mujoco's bind, the
    # bind failure ends the wait at once with the same error.
    import terramech.viz.replay as replay_module

    monkeypatch.setattr(replay_module, "check_port_free", lambda port: None)
    start = time.monotonic()
    with pytest.raises(ValueError, match=f"port {busy_port} is already in use"):
        Replay(load_recording(results), web=True, port=busy_port)
    assert time.monotonic() - start < 10.0


@pytest.mark.subprocess
def test_busy_port_in_a_fresh_process(results, busy_port, terramech_process):
    env = {
        k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")
    }
    start = time.monotonic()
    done = terramech_process("replay", str(results), "--port", str(busy_port), env=env)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(
        f"terramech: error: --port {busy_port} is already in use"
    )
    assert time.monotonic() - start < 30.0  # Python and MuJoCo start, then one check


def test_a_port_bound_for_a_viewer_is_claimed_at_once():
    """Two sockets with SO_REUSEADDR may both bind a port while neither
    listens: a replay starting beside another could bind the other's port
    and print an address the other answers (its token: 403; a flaky test
    once). The viewer's socket listens as soon as it is bound, so a second
    bind of its port fails and mujoco's scan moves on to the next port."""
    from mujoco.studio.web import web_server

    from terramech.viz.web_guard import Guard, guarded_server

    with guarded_server(Guard()):
        first = web_server.bind_public_socket("::", 0)
    try:
        port = first.getsockname()[1]
        rival = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        rival.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        with rival, pytest.raises(OSError):  # EADDRINUSE: the port is claimed
            rival.bind((LOOPBACK, port))
        with guarded_server(Guard()):
            second = web_server.bind_public_socket("::", 0)
        with second:
            assert second.getsockname()[1] != port
    finally:
        first.close()

"""The viewer's server refuses requests that are not from its own page with its token (403), with real
HTTP and websocket clients against a real viser server."""
import http.client
import http.server
import logging
import socket
import threading

import pytest
from websockets.datastructures import Headers
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from dmvsnet.errors import DMVSNetError
from dmvsnet.report.viewer_access import ViewerAccess
from dmvsnet.report.viewer_server import listen, start_viser


@pytest.fixture(scope="module")
def served():
    """A bare viser server behind the checks, on 127.0.0.1 and a free port: (access, port)."""
    sock = listen("127.0.0.1", 0)
    access = ViewerAccess("127.0.0.1", sock.getsockname()[1])
    server = start_viser(sock, access)
    assert server.get_port() == access.port
    yield access, access.port
    server.stop()


def _get(port, path, headers=None):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        c.request("GET", path, headers=headers or {})
        r = c.getresponse()
        return r.status, r.getheader("Set-Cookie"), r.read()
    finally:
        c.close()


def _websocket(port, token, origin=None, host=None, cookie=None):
    """Open the viewer's websocket as viser's client does; returns its first message (bytes)."""
    import viser

    query = f"/?token={token}" if token else "/"
    sock = socket.create_connection(("127.0.0.1", port), timeout=10)
    headers = {"Cookie": cookie} if cookie else None
    # the URL names the Host header; the socket goes to the server whatever the name
    with connect(f"ws://{host or f'127.0.0.1:{port}'}{query}", sock=sock, origin=origin,
                 additional_headers=headers, subprotocols=[f"viser-v{viser.__version__}"],
                 open_timeout=10) as ws:
        return ws.recv(timeout=10)


def test_the_page_itself_loads_with_the_token_and_sets_the_cookie(served):
    access, port = served
    status, cookie, body = _get(port, f"/?token={access.token}")
    assert status == 200 and b"<html" in body.lower()
    assert cookie.startswith(f"{access.cookie_name}={access.token};")
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    # a reload without the query carries the cookie instead, among other sites' cookies of this host
    status, cookie, _ = _get(port, "/", {"Cookie": f"{access.cookie_name}={access.token}"})
    assert status == 200 and cookie is None
    others = f'x={{"a": [1, 2]}}; bad\\cookie=1; {access.cookie_name}={access.token}; y=2'
    assert _get(port, "/", {"Cookie": others})[0] == 200


def test_http_with_a_foreign_host_no_token_or_a_wrong_token_is_refused(served, caplog):
    access, port = served
    with caplog.at_level(logging.WARNING, "dmvsnet"):
        status, _, body = _get(port, f"/?token={access.token}", {"Host": "evil.example"})
        assert status == 403 and b"<html" not in body.lower()
        assert "Host 'evil.example' is not this viewer's address" in caplog.text
        assert _get(port, f"/?token={access.token}", {"Host": f"evil.example:{port}"})[0] == 403
        assert _get(port, "/")[0] == 403
        assert _get(port, "/?token=guess")[0] == 403
        assert _get(port, "/", {"Cookie": f"{access.cookie_name}=guess"})[0] == 403
        assert "no valid token" in caplog.text


def test_websocket_from_the_pages_own_origin_is_accepted(served):
    access, port = served
    assert len(_websocket(port, access.token, origin=f"http://127.0.0.1:{port}")) > 0
    # the cookie the page set serves as well, and localhost is the same machine
    assert len(_websocket(port, None, origin=f"http://localhost:{port}", host=f"localhost:{port}",
                          cookie=f"{access.cookie_name}={access.token}")) > 0


def test_websocket_from_another_origin_is_refused(served, caplog):
    access, port = served
    with caplog.at_level(logging.WARNING, "dmvsnet"), pytest.raises(InvalidStatus) as refused:
        _websocket(port, access.token, origin="http://evil.example")
    assert refused.value.response.status_code == 403
    assert "Origin 'http://evil.example' is not this viewer's page" in caplog.text
    for origin in ("null", f"http://127.0.0.1:{port}.evil.example", f"https://evil.example:{port}"):
        with pytest.raises(InvalidStatus):
            _websocket(port, access.token, origin=origin)


def test_websocket_with_a_foreign_host_is_refused(served):
    """DNS rebinding: evil.example resolves to 127.0.0.1, so its page is same-origin with itself."""
    access, port = served
    with pytest.raises(InvalidStatus) as refused:
        _websocket(port, access.token, origin=f"http://evil.example:{port}", host=f"evil.example:{port}")
    assert refused.value.response.status_code == 403


def test_websocket_without_the_token_is_refused(served):
    _, port = served
    with pytest.raises(InvalidStatus) as refused:
        _websocket(port, None, origin=f"http://127.0.0.1:{port}")
    assert refused.value.response.status_code == 403


@pytest.mark.parametrize("bind, host, allowed", [
    ("127.0.0.1", "localhost:9000", True),  # an SSH tunnel's other port
    ("127.0.0.1", "[::1]:8080", True),
    ("127.0.0.1", "127.0.0.1.evil.example:8080", False),
    ("127.0.0.1", "192.168.1.5:8080", False),
    ("::1", "[::1]:8080", True),
    ("192.168.1.5", "192.168.1.5:8080", True),
    ("192.168.1.5", "localhost:8080", False),
    ("0.0.0.0", "anything.example:8080", True),  # a wildcard bind: the token stands alone
])
def test_host_names_each_bind_answers(bind, host, allowed):
    access = ViewerAccess(bind, 8080)
    headers = Headers(Host=host, Origin=f"http://{host}")
    reason = access.refusal(f"/?token={access.token}", headers)
    assert (reason is None) == allowed, reason


def test_two_host_headers_are_refused():
    access = ViewerAccess("127.0.0.1", 8080)
    headers = Headers([("Host", "127.0.0.1:8080"), ("Host", "evil.example")])
    assert "2 Host headers" in access.refusal(f"/?token={access.token}", headers)


def test_printed_url_of_a_wildcard_or_ipv6_bind():
    assert ViewerAccess("0.0.0.0", 8080, "t").url == "http://127.0.0.1:8080/?token=t"
    assert ViewerAccess("::1", 8081, "t").url == "http://[::1]:8081/?token=t"
    assert ViewerAccess("127.0.0.1", 8080).token != ViewerAccess("127.0.0.1", 8080).token


def test_a_viser_that_no_longer_serves_through_websockets_is_refused_loudly(monkeypatch):
    """If viser bypasses the hooked call, its unchecked server is stopped and the command fails."""
    import viser

    stopped = []

    class Bypassing:
        def __init__(self, **kwargs):
            pass

        def stop(self):
            stopped.append(True)

    monkeypatch.setattr(viser, "ViserServer", Bypassing)
    sock = listen("127.0.0.1", 0)
    with pytest.raises(DMVSNetError, match="cannot check who connects"):
        start_viser(sock, ViewerAccess("127.0.0.1", sock.getsockname()[1]))
    assert stopped == [True] and sock.fileno() == -1


class _OtherSite(http.server.BaseHTTPRequestHandler):
    """Another local web page (a dev server, a notebook): another origin than the viewer's."""

    def do_GET(self):
        body = b"<html><body>another site</body></html>"
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):
        pass


def test_a_real_browser_on_another_site_cannot_open_the_websocket(served, page):
    """Cross-site websocket hijacking, in chromium: even knowing the token, another origin is refused.
    (The other site is local: chromium itself blocks a public site's requests to 127.0.0.1.)"""
    import viser

    access, port = served
    other = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _OtherSite)
    threading.Thread(target=other.serve_forever, daemon=True).start()
    try:
        page.goto(f"http://localhost:{other.server_address[1]}/")
        script = """([url, protocol]) => new Promise(done => {
            const ws = new WebSocket(url, [protocol]);
            ws.onopen = () => done("open"); ws.onerror = () => done("error");
        })"""
        opened = page.evaluate(script, [f"ws://127.0.0.1:{port}/?token={access.token}",
                                        f"viser-v{viser.__version__}"])
        assert opened == "error"
        # the same script from the viewer's own page opens it: the refusal above is the Origin's
        page.goto(access.url)
        assert page.evaluate(script, [f"ws://127.0.0.1:{port}/", f"viser-v{viser.__version__}"]) == "open"
    finally:
        other.shutdown()
        other.server_close()

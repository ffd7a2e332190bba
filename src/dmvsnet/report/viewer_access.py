"""Who may use ``dmvsnet view``'s server: the holder of a random token, from the viewer's own page.

A web server on the user's machine is reachable from every web page the user's browser opens. Two
attacks follow (viser alone defends against neither):

* cross-site websocket hijacking: a page on ``evil.example`` opens ``ws://127.0.0.1:8080``; browsers
  do not apply the same-origin policy to websockets, so it reads the scene;
* DNS rebinding: ``evil.example`` re-resolves to 127.0.0.1, so the attacker's page *is* same-origin
  with the viewer (only its ``Host`` header, ``evil.example:8080``, tells it apart).

Every request must therefore pass three checks, each enough against both attacks on its own, so
that a mistake in one leaves the others:

1. **token**: the URL the command prints carries ``?token=<random>``; the page's response sets it as
   an ``HttpOnly; SameSite=Strict`` cookie named after the port, so the page's own later requests
   (its websocket, a reload without the query) carry it. Another site cannot read the URL, and the
   browser does not send a ``SameSite=Strict`` cookie with another site's requests. This is what
   Jupyter does; it holds for every bind address, including 0.0.0.0 where the names the machine
   answers to cannot be listed reliably.
2. **Host**: for a loopback bind, the host name must be localhost, 127.0.0.1 or [::1]; for a
   specific address, that address or this machine's name; for a wildcard bind (0.0.0.0, ::) any
   name (the token stands alone there). The port in ``Host`` is not compared: an SSH tunnel
   ``-L 9000:localhost:8080`` legitimately sends ``localhost:9000``, and rebinding attacks differ
   in the name, not the port.
3. **Origin**: absent (a non-browser client: browsers always send it with a websocket), or the
   ``http://`` origin of the ``Host`` it was sent to, i.e. the request comes from the viewer's own
   page.

A refused request gets HTTP 403 and a warning in the log naming the reason.
"""
from __future__ import annotations

import hmac
import http
import ipaddress
import logging
import secrets
import socket
from dataclasses import dataclass, field
from typing import Callable, Optional
from urllib.parse import parse_qs, urlsplit

logger = logging.getLogger(__name__)

LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "[::1]"})
WILDCARDS = frozenset({"", "0.0.0.0", "::"})
TOKEN_PARAM = "token"

# websockets' process_request: (connection, request) -> a response to send instead, or None.
ProcessRequest = Callable[..., object]


def url_host(host: str) -> str:
    """``host`` as it is written in a URL (an IPv6 address in brackets), lower case."""
    host = host.lower()
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or "localhost") names this machine's loopback interface."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _host_name(header: str) -> str:
    """The name part of a ``Host`` header (``[::1]:8080`` -> ``[::1]``, ``a:80`` -> ``a``)."""
    header = header.strip().lower()
    if header.startswith("["):
        return header[:header.find("]") + 1] if "]" in header else header
    return header.rpartition(":")[0] if header.count(":") == 1 else header


@dataclass(frozen=True)
class ViewerAccess:
    """The checks of the module docstring for a server listening on ``host``:``port``."""

    host: str
    port: int
    token: str = field(default_factory=lambda: secrets.token_urlsafe(24), repr=False)

    @property
    def cookie_name(self) -> str:
        # named after the port: cookies are shared by all ports of a host, and a second viewer on
        # the same machine must not overwrite the first one's
        return f"dmvsnet-view-{self.port}"

    @property
    def url(self) -> str:
        """The address to open in a browser, with the token (a wildcard bind: this machine's loopback)."""
        host = self.host.lower()
        if host in WILDCARDS:
            host = "[::1]" if host == "::" else "127.0.0.1"
        return f"http://{url_host(host)}:{self.port}/?{TOKEN_PARAM}={self.token}"

    def _allowed_host(self, name: str) -> bool:
        host = self.host.lower()
        if host in WILDCARDS:
            return True
        if is_loopback(host):
            return name in LOOPBACK_NAMES or name == url_host(host)
        return name in {url_host(host), socket.gethostname().lower()}

    def _query_token(self, path: str) -> Optional[str]:
        values = parse_qs(urlsplit(path).query).get(TOKEN_PARAM)
        return values[-1] if values else None

    def _cookie_token(self, headers) -> Optional[str]:
        # split by hand: http.cookies drops every cookie after one it cannot parse, and other local
        # servers (notebooks, dev servers) leave all sorts of cookies on 127.0.0.1
        for header in headers.get_all("Cookie"):
            for pair in header.split(";"):
                name, _, value = pair.strip().partition("=")
                if name == self.cookie_name:
                    return value.strip('"')
        return None

    def _token_matches(self, candidate: Optional[str]) -> bool:
        return candidate is not None and hmac.compare_digest(candidate.encode(), self.token.encode())

    def refusal(self, path: str, headers) -> Optional[str]:
        """Why a request for ``path`` with ``headers`` (websockets ``Headers``) is refused, or None."""
        hosts = headers.get_all("Host")
        if len(hosts) != 1:
            return f"{len(hosts)} Host headers"
        if not self._allowed_host(_host_name(hosts[0])):
            return f"Host {hosts[0]!r} is not this viewer's address"
        origins = headers.get_all("Origin")
        if origins and (len(origins) > 1 or origins[0].lower() != f"http://{hosts[0].strip().lower()}"):
            return f"Origin {', '.join(origins)!r} is not this viewer's page"
        if not (self._token_matches(self._query_token(path))
                or self._token_matches(self._cookie_token(headers))):
            return "no valid token (open the URL `dmvsnet view` printed)"
        return None

    def guard(self, inner: Optional[ProcessRequest]) -> ProcessRequest:
        """websockets' ``process_request`` hook: refuse with 403 what :meth:`refusal` refuses, else
        ``inner`` (viser's file server; None for a websocket upgrade), setting the token cookie on
        responses to requests whose URL carried the token."""

        def process_request(connection, request):
            reason = self.refusal(request.path, request.headers)
            if reason is not None:
                logger.warning("refused a request for %s from %s: %s", urlsplit(request.path).path,
                               _peer(connection), reason)
                return connection.respond(http.HTTPStatus.FORBIDDEN,
                                          "403 Forbidden: open the URL `dmvsnet view` printed\n")
            response = inner(connection, request) if inner is not None else None
            if response is not None and self._token_matches(self._query_token(request.path)):
                response.headers["Set-Cookie"] = (f"{self.cookie_name}={self.token}; Path=/; HttpOnly; "
                                                  "SameSite=Strict")
            return response

        return process_request


def _peer(connection) -> str:
    address = getattr(connection, "remote_address", None)
    return f"{address[0]}:{address[1]}" if address else "?"


__all__ = ["ViewerAccess", "TOKEN_PARAM", "is_loopback", "url_host"]

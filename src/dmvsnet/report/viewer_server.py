"""viser's server on a socket that dmvsnet bound, with :mod:`dmvsnet.report.viewer_access`'s checks.

viser (written against 1.1.1) has a hook for neither. ``ViserServer(host, port)`` binds in a thread
of its own; on *any* ``OSError`` it tries the next port, 1000 times, and then waits forever for a
server that never started (an address that cannot be bound hung ``dmvsnet view`` with no message).
And it hands the websockets library a ``process_request`` of its own, its file server, with no way
to add to it.

viser does both through one call of a public, documented API of the websockets library:
``websockets.asyncio.server.serve(handler, host, port, process_request=..., ...)``. So:

* :func:`listen` binds the socket here, in the caller's thread, where a failure is a
  :class:`DMVSNetError` at once ("the next free port" is done here too, and only when asked);
* :func:`start_viser` replaces that function, only while ``ViserServer``'s constructor runs, by one
  that turns viser's call (the one for our host) into ``serve(handler, sock=<our socket>,
  process_request=<checks, then viser's>, ...)``, and passes any other call through unchanged.

If a later viser stops making that call, it binds a port itself (ours is taken, so the next one,
never hanging) and :func:`start_viser` stops it and raises: the viewer never runs unchecked.
"""
from __future__ import annotations

import contextlib
import errno
import io
import logging
import os
import socket
import threading
from typing import Any

from dmvsnet.errors import DMVSNetError
from dmvsnet.report.viewer_access import ViewerAccess, url_host

logger = logging.getLogger(__name__)

NEXT_FREE_TRIES = 100  # ports tried from the default one when it is taken
TESTED_VISER = "1.1.1"

# serializes the (brief) replacement of websockets' serve between viewers started from several threads
_SERVE_LOCK = threading.Lock()


def _bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on the first address ``host`` resolves to (as asyncio binds one)."""
    family, kind, proto, _, address = socket.getaddrinfo(
        host or None, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)[0]
    sock = socket.socket(family, kind, proto)
    try:
        if os.name == "posix":  # as asyncio: a port left in TIME_WAIT by a previous viewer is reusable
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if family == socket.AF_INET6:
            sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
        sock.bind(address)
        sock.listen(100)
        sock.setblocking(False)
    except BaseException:
        sock.close()
        raise
    return sock


def listen(host: str, port: int, next_free: bool = False) -> socket.socket:
    """A socket listening on ``host``:``port`` (0: a port the system picks). With ``next_free``, a
    taken port moves on to the next one, up to :data:`NEXT_FREE_TRIES`; any other failure (an
    address this machine does not have, a name that does not resolve) is a :class:`DMVSNetError`
    "cannot listen on HOST:PORT: reason" at once."""
    last = min(port + NEXT_FREE_TRIES - 1, 65535) if next_free and port else port
    for attempt in range(port, last + 1):
        try:
            return _bind(host, attempt)
        except OSError as e:
            if attempt < last and e.errno == errno.EADDRINUSE:
                continue
            ports = f"{port}-{attempt}" if attempt != port else f"{port}"
            raise DMVSNetError(f"cannot listen on {url_host(host)}:{ports}: {e.strerror or e}") from None
    raise AssertionError("unreachable")  # the loop returns or raises


def start_viser(sock: socket.socket, access: ViewerAccess) -> Any:
    """A ``viser.ViserServer`` serving on ``sock`` (listening, from :func:`listen`), every request
    checked by ``access``. Raises :class:`DMVSNetError` if the installed viser cannot be hooked."""
    import viser
    import websockets.asyncio.server as ws_server

    original = ws_server.serve
    hooked = []

    def serve(handler, host=None, port=None, **kwargs):
        if host != access.host or hooked:
            return original(handler, host, port, **kwargs)
        hooked.append(port)
        kwargs["process_request"] = access.guard(kwargs.get("process_request"))
        return original(handler, sock=sock, **kwargs)

    with _SERVE_LOCK:
        ws_server.serve = serve
        try:
            # viser prints a banner with its address, which lacks the token and so only gets a 403
            with contextlib.redirect_stdout(io.StringIO()):
                server = viser.ViserServer(host=access.host, port=access.port, verbose=False)
        except BaseException:
            sock.close()
            raise
        finally:
            ws_server.serve = original
    if not hooked:
        server.stop()
        sock.close()
        raise DMVSNetError(f"viser {viser.__version__} no longer starts its server through "
                           "websockets.asyncio.server.serve, so dmvsnet view cannot check who connects; "
                           f"it was written for viser {TESTED_VISER}: pip install 'viser=={TESTED_VISER}'")
    return server


__all__ = ["listen", "start_viser", "NEXT_FREE_TRIES"]

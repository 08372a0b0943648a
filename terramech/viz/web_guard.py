"""The web replay's server guard: only its user, on loopback, reaches it.

``mujoco.studio``'s web viewer binds every interface, prints a banner naming
the machine, sends ``Access-Control-Allow-Origin: *`` and checks neither
``Host`` nor ``Origin``. :func:`guarded_server` launches it behind a
:class:`Guard` instead: bound to ``127.0.0.1``; every request must name the
server in ``Host`` (``127.0.0.1:PORT`` or ``localhost:PORT``, else 421: a
DNS-rebinding page names its own host), come from its own origin
(``Origin`` and ``Sec-Fetch-Site``, required on WebSocket upgrades, else
403) and carry a random token (in the printed address, then in an HttpOnly,
SameSite=Strict cookie; else 403: other users of the machine reach
127.0.0.1 too). Models dropped onto the page are refused and the wildcard
CORS header is dropped. :func:`check_port_free` makes a busy port one clear
error before anything starts. :mod:`terramech.viz.replay` uses it.
"""

import contextlib
import errno
import threading
import time as _time

from terramech.errors import InputError

__all__ = [
    "LOOPBACK",
    "WS_CLOSE_CONTROLLER_TAKEN",
    "Guard",
    "check_port_free",
    "guarded_server",
    "port_in_use",
    "wait_listening",
]

#: The only interface the web viewer listens on.
LOOPBACK = "127.0.0.1"


def port_in_use(port: int) -> InputError:
    """The error of a ``--port`` another program listens on."""
    return InputError(
        "port",
        f"{port} is already in use on {LOOPBACK}: another program, or another "
        "replay, listens there. Give another port, or 0 for a free one.",
    )


def check_port_free(port: int) -> None:
    """Raise the port's InputError if 127.0.0.1:port cannot be bound (0: any)."""
    import socket

    if port == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        # As mujoco.studio binds it: a port left in TIME_WAIT counts as free.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((LOOPBACK, port))
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                raise port_in_use(port) from None
            raise InputError(
                "port",
                f"{port} cannot be bound on {LOOPBACK} ({error.strerror}). Give "
                "another port (1024 or above), or 0 for a free one.",
            ) from None


def wait_listening(port: int, timeout: float) -> None:
    """Return once the server accepts connections on 127.0.0.1:port.

    The address is printed only once a browser can connect.
    """
    import socket

    deadline = _time.monotonic() + timeout
    while True:
        try:
            with socket.create_connection((LOOPBACK, port), timeout=1.0):
                return
        except OSError:
            if _time.monotonic() > deadline:
                raise RuntimeError(
                    f"the web viewer bound {LOOPBACK}:{port} but does not accept "
                    f"connections after {timeout:g} s."
                ) from None
            _time.sleep(0.05)


# --------------------------------------------------------------------------
# Who the web viewer serves.

#: WebSocket close code mujoco's page reads as "another page took control".
WS_CLOSE_CONTROLLER_TAKEN = 4001
#: Sec-Fetch-Site values of a request the page itself made, or the user typed.
_FETCH_SITES = ("same-origin", "none")


class Guard:
    """The checks in front of ``mujoco.studio``'s web server.

    Every request (page, files, ``/model``, WebSocket upgrades) must

    * name this server in ``Host``: ``127.0.0.1:PORT`` or ``localhost:PORT``,
      else 421 (a DNS-rebinding page names its own host);
    * come from this server's own origin: an ``Origin`` header, where there
      is one, equal to ``http://`` + ``Host``, and one on every WebSocket
      upgrade (browsers always send it there); a ``Sec-Fetch-Site`` header,
      where there is one, ``same-origin`` or ``none`` (typed in); else 403;
    * carry the replay's random token: ``?token=`` in the printed address,
      after which the page holds it in an HttpOnly, SameSite=Strict cookie
      (named for the port) that its own requests send; else 403, so other
      users of this machine, who can reach 127.0.0.1 too, are refused.

    ``/drop`` (dropping a model onto the page loads it) is refused: a replay
    shows its recording. Refusals are short plain-text responses with none
    of the viewer's headers. Responses lose mujoco's
    ``Access-Control-Allow-Origin: *`` and say
    ``Cross-Origin-Resource-Policy: same-origin``. A page that opens the UI
    stream for the first time (or again, after a reload) takes control from
    the pages before it, which go on watching: mujoco's server would refuse
    it (the page then shows no Replay window and "Connecting...").
    """

    def __init__(self) -> None:
        import secrets

        self.token = secrets.token_urlsafe(24)
        self.port = 0  # set when the server starts, from its socket
        self.serving = False
        self._serving = threading.Event()
        self._bound = threading.Event()
        self._address: tuple = ("", 0)
        self._busy = 0
        self._pages: dict = {}  # live /ui connection -> (session id, done event)
        self._sessions: set[str] = set()

    # -- binding ------------------------------------------------------------

    def bound(self, address: tuple) -> None:
        """Record the (host, port) the viewer's socket bound."""
        self._address = address[:2]
        self._bound.set()

    def bind_failed(self, port: int) -> None:
        """Record that the requested port was taken (ends :meth:`wait_bound`)."""
        self._busy = port
        self._bound.set()

    def wait_serving(self, timeout: float) -> bool:
        """Whether mujoco's server thread started serving through this guard.

        False if it did not within ``timeout`` seconds, or did without the
        port (then every request would be refused).
        """
        return self._serving.wait(timeout) and self.serving

    def wait_bound(self, timeout: float) -> tuple:
        """(host, port) the viewer bound; the port's InputError if it was taken."""
        if not self._bound.wait(timeout):
            raise RuntimeError(f"the web viewer did not start within {timeout:g} s")
        if self._busy:
            raise port_in_use(self._busy)
        return self._address

    # -- requests -----------------------------------------------------------

    @property
    def cookie(self) -> str:
        """The name of the token's cookie (cookies do not tell ports apart)."""
        return f"terramech_replay_{self.port}"

    def _given_token(self, request) -> bool:
        """Whether the request's query holds the token."""
        import hmac
        import urllib.parse

        query = urllib.parse.urlsplit(request.path).query
        given = urllib.parse.parse_qs(query).get("token", [])
        token = self.token.encode()
        return any(hmac.compare_digest(g.encode(), token) for g in given)

    def _has_cookie(self, request) -> bool:
        import hmac
        from http.cookies import CookieError, SimpleCookie

        jar: SimpleCookie = SimpleCookie()
        for header in request.headers.get_all("Cookie"):
            with contextlib.suppress(CookieError):
                jar.load(header)
        morsel = jar.get(self.cookie)
        return morsel is not None and hmac.compare_digest(
            morsel.value.encode(), self.token.encode()
        )

    def refusal(self, request) -> tuple[int, str] | None:
        """(status, reason) for a request not to serve, None for one to serve."""
        import urllib.parse

        headers = request.headers
        hosts = headers.get_all("Host")
        host = hosts[0].strip().lower() if len(hosts) == 1 else ""
        if not self.port or host not in (
            f"{LOOPBACK}:{self.port}",
            f"localhost:{self.port}",
        ):
            return 421, (
                f"this viewer answers to http://{LOOPBACK}:{self.port}/ only; the "
                "request named another host"
            )
        origins = [o.strip().lower() for o in headers.get_all("Origin")]
        upgrade = any("websocket" in v.lower() for v in headers.get_all("Upgrade"))
        if (upgrade and not origins) or any(o != f"http://{host}" for o in origins):
            return 403, "only pages of this viewer's own origin are served"
        sites = [s.strip().lower() for s in headers.get_all("Sec-Fetch-Site")]
        if any(site not in _FETCH_SITES for site in sites):
            return 403, "only pages of this viewer's own origin are served"
        if urllib.parse.urlsplit(request.path).path == "/drop":
            return 403, "a replay shows its recording; it loads no dropped model"
        if not (self._given_token(request) or self._has_cookie(request)):
            return 403, (
                "the request lacks this replay's token; open the address "
                "`terramech replay` printed"
            )
        return None

    def process_request(self, inner):
        """Wrap mujoco's ``process_request``: refusals first, then mujoco's."""

        def process_request(connection, request):
            refused = self.refusal(request)
            if refused is not None:
                status, reason = refused
                return connection.respond(status, f"{reason}.\n")
            return inner(connection, request) if inner is not None else None

        return process_request

    def process_response(self, inner):
        """Wrap mujoco's ``process_response``: no wildcard CORS; the cookie."""

        def process_response(connection, request, response):
            if self.refusal(request) is not None:
                return None  # the refusal as it is: none of the viewer's headers
            if inner is not None:
                response = inner(connection, request, response) or response
            headers = response.headers
            for name in ("Access-Control-Allow-Origin", "Cross-Origin-Resource-Policy"):
                if name in headers:
                    del headers[name]
            headers["Cross-Origin-Resource-Policy"] = "same-origin"
            for name in ("Cross-Origin-Opener-Policy", "Cross-Origin-Embedder-Policy"):
                values = headers.get_all(name)
                if len(values) > 1:  # mujoco sends them twice
                    del headers[name]
                    headers[name] = values[0]
            if self._given_token(request):
                headers["Set-Cookie"] = (
                    f"{self.cookie}={self.token}; Path=/; HttpOnly; SameSite=Strict"
                )
            return response

        return process_response

    def handler(self, inner):
        """Wrap mujoco's WebSocket handler: a new page takes control."""
        import asyncio
        import urllib.parse

        async def handler(ws) -> None:
            split = urllib.parse.urlsplit(ws.request.path)
            if split.path != "/ui":
                await inner(ws)
                return
            sid = urllib.parse.parse_qs(split.query).get("sid", [""])[0]
            new = not sid or sid not in self._sessions
            self._sessions.add(sid)
            older = [
                (page, done)
                for page, (page_sid, done) in list(self._pages.items())
                if new or page_sid == sid  # a new page, or this one reloaded
            ]
            for page, done in older:
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(
                        page.close(WS_CLOSE_CONTROLLER_TAKEN, "control taken"), 2.0
                    )
                with contextlib.suppress(asyncio.TimeoutError):
                    await asyncio.wait_for(done.wait(), 5.0)
            done = asyncio.Event()
            self._pages[ws] = (sid, done)
            try:
                await inner(ws)
            finally:
                self._pages.pop(ws, None)
                done.set()

        return handler

    def serve(self, serve):
        """Wrap ``websockets``' ``serve`` as mujoco's server calls it."""

        def guarded(handler, *args, **kwargs):
            sock = kwargs.get("sock")
            self.port = int(sock.getsockname()[1]) if sock is not None else 0
            kwargs["process_request"] = self.process_request(
                kwargs.get("process_request")
            )
            kwargs["process_response"] = self.process_response(
                kwargs.get("process_response")
            )
            self.serving = bool(self.port)  # without the port, every Host fails
            self._serving.set()
            return serve(self.handler(handler), *args, **kwargs)

        return guarded


#: One web viewer starts at a time: the patches below are module-wide.
_LAUNCH = threading.Lock()


@contextlib.contextmanager
def guarded_server(guard: Guard):
    """Launch ``mujoco.studio``'s web server on 127.0.0.1, behind ``guard``.

    ``WebViewer`` binds its socket in its constructor to the hard-coded host
    ``::`` (every interface), prints a banner naming the machine, and its
    server thread calls ``websockets``' ``serve`` with handlers that send
    ``Access-Control-Allow-Origin: *`` and check neither ``Host`` nor
    ``Origin``. For the duration of the launch (until the server listens)
    the bind function binds the loopback address (a port from 8080, or any
    free one when 8080 to 8099 are all taken), the banner is silenced (the
    replay prints its own address) and ``serve`` is wrapped by ``guard``
    (:class:`Guard`). Everything is restored on exit.
    """
    import socket

    from mujoco.studio import web_viewer
    from mujoco.studio.web import web_server

    with _LAUNCH:
        bind = web_server.bind_public_socket
        banner = web_viewer._print_url_banner
        serve = web_server.serve

        def bind_loopback(host: str, port: int = 0):
            del host
            try:
                sock = bind(LOOPBACK, port)
            except RuntimeError:
                if port:
                    guard.bind_failed(port)
                    raise
                sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                sock.bind((LOOPBACK, 0))  # 8080-8099 are all taken
            # Listen at once: two sockets with SO_REUSEADDR may both bind a
            # port while neither listens, so a replay starting beside another
            # could bind the other's port and print an address the other
            # answers (403: its token). Listening claims the port; the
            # server's own listen later only sets the backlog again.
            sock.listen(socket.SOMAXCONN)
            guard.bound(sock.getsockname())
            return sock

        web_server.bind_public_socket = bind_loopback
        web_viewer._print_url_banner = lambda host, port: None
        web_server.serve = guard.serve(serve)
        try:
            yield guard
        finally:
            web_server.bind_public_socket = bind
            web_viewer._print_url_banner = banner
            web_server.serve = serve

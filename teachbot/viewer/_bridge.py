"""The meshcat server process: meshcat's ZMQ/websocket bridge on free ports.

Run as a script (``python -u _bridge.py --parent PID``) by `teachbot.viewer.server`; it does
not import teachbot.  It differs from ``meshcat-server`` in three ways: both ports are free
ones picked by the operating system (never the shared defaults 6000 / 7000), the URLs are
printed as ``zmq_url=...`` / ``web_url=...`` lines, and it exits on its own when the process
that started it is gone (so even a killed teachbot leaves no server behind).  Its websockets
also send without delay (TCP_NODELAY): a switch is about ten small messages.

It is also closed to other people: the web server listens on one address only (127.0.0.1
unless ``--listen`` says otherwise; meshcat's own ``listen(port)`` binds every interface) and
the zmq socket always on 127.0.0.1.  Every page, file and websocket is under a secret path
``/TOKEN/`` made for this run; a request without it gets 404, with a wrong one 403.
"""

from __future__ import annotations

import argparse
import contextlib
import hmac
import importlib.util
import os
import secrets
import socket
import sys
import types
import warnings
from pathlib import Path

warnings.filterwarnings(
    "ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning
)

PORT_ATTEMPTS = 20
PARENT_CHECK_MS = 500
ZMQ_HOST = "127.0.0.1"
TOKEN_BYTES = 24
# The page meshcat ships connects to ws://HOST/ (no token); ours to the tokened websocket.
_CONNECT_CALL = "viewer.connect();"


def _free_port(host: str) -> int:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]


def _token_ok(given: str, token: str) -> bool:
    return hmac.compare_digest(given.encode("utf-8", "replace"), token.encode("ascii"))


def _import_bridge_class():
    """meshcat's ZMQWebSocketBridge, without running meshcat's package ``__init__``.

    That ``__init__`` imports meshcat's client side (IPython, PIL, numpy: about a second);
    the server needs only ``meshcat.servers``.  This process is the server alone, so a bare
    package object standing in for ``meshcat`` harms nothing.
    """
    spec = importlib.util.find_spec("meshcat")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("No module named 'meshcat'")
    if "meshcat" not in sys.modules:
        package = types.ModuleType("meshcat")
        package.__path__ = list(spec.submodule_search_locations)
        package.__spec__ = spec
        sys.modules["meshcat"] = package
    from meshcat.servers import zmqserver

    # Small websocket messages (a switch is about ten) can otherwise be held back by Nagle's
    # algorithm until the browser's delayed ACK arrives.
    handler = zmqserver.WebSocketHandler
    if not getattr(handler, "_teachbot_nodelay", False):
        opened = handler.open

        def open_without_delay(self, *args, **kwargs):
            self.set_nodelay(True)
            return opened(self, *args, **kwargs)

        handler.open = open_without_delay
        handler._teachbot_nodelay = True
    return zmqserver.ZMQWebSocketBridge


def _guarded_bridge_class(token: str, host: str):
    """meshcat's bridge with every route under ``/TOKEN/`` and the web server on ``host`` only."""
    import tornado.web

    ZMQWebSocketBridge = _import_bridge_class()
    from meshcat.servers import zmqserver

    viewer_root = Path(zmqserver.VIEWER_ROOT)

    class TokenCheck:
        def prepare(self):
            if not _token_ok(self.path_kwargs.get("token", ""), token):
                raise tornado.web.HTTPError(403)
            return super().prepare()

    class Page(TokenCheck, tornado.web.RequestHandler):
        def get(self, token: str) -> None:
            page = (viewer_root / zmqserver.VIEWER_HTML).read_text(encoding="utf-8")
            connect = f'viewer.connect("ws://" + location.host + "/{token}/websocket");'
            self.set_header("Content-Type", "text/html; charset=utf-8")
            self.set_header("Cache-Control", "no-store")
            self.write(page.replace(_CONNECT_CALL, connect))

    class Files(TokenCheck, zmqserver.StaticFileHandlerNoCache):
        async def get(self, token: str, path: str, include_body: bool = True) -> None:
            await super().get(path, include_body)

    class Socket(TokenCheck, zmqserver.WebSocketHandler):
        def open(self, token: str) -> None:
            return super().open()

    class GuardedBridge(ZMQWebSocketBridge):
        def make_app(self):
            app = tornado.web.Application(
                [
                    (r"/(?P<token>[^/]+)/static/(?:index\.html)?", Page),
                    (r"/(?P<token>[^/]+)/static/(?P<path>.+)", Files, {"path": str(viewer_root)}),
                    (r"/(?P<token>[^/]+)/websocket", Socket, {"bridge": self}),
                ]
            )
            listen = app.listen

            def listen_on_host(port, **kwargs):
                return listen(port, address=host, **kwargs)

            app.listen = listen_on_host
            return app

    return GuardedBridge


def _make_bridge(host: str, token: str):
    import zmq

    bridge_class = _guarded_bridge_class(token, host)
    last_error: Exception | None = None
    for _ in range(PORT_ATTEMPTS):
        try:
            # "*" lets zmq pick the port itself (no race); the web port is picked just
            # before binding, so another process may take it first: then try again.
            bridge = bridge_class(zmq_url=f"tcp://{ZMQ_HOST}:*", host=host, port=_free_port(host))
        except OSError as exc:
            last_error = exc
            continue
        bridge.zmq_url = bridge.zmq_socket.getsockopt(zmq.LAST_ENDPOINT).decode()
        shown_host = f"[{host}]" if ":" in host else host
        bridge.web_url = f"http://{shown_host}:{bridge.fileserver_port}/{token}/static/"
        return bridge
    raise OSError(f"no free port for the meshcat web server ({last_error})")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--parent", type=int, default=None, help="exit when this process is gone")
    parser.add_argument("--host", default="127.0.0.1", help="address the web server listens on")
    parser.add_argument("--log", default=None, help="this server's log file, removed if orphaned")
    args = parser.parse_args(argv)

    import tornado.ioloop

    bridge = _make_bridge(args.host, secrets.token_urlsafe(TOKEN_BYTES))
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)

    if args.parent is not None:
        parent = args.parent

        def check_parent() -> None:
            # Orphaned processes are re-parented, so getppid() changes when teachbot dies.
            if os.getppid() != parent:
                bridge.ioloop.stop()

        tornado.ioloop.PeriodicCallback(check_parent, PARENT_CHECK_MS).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    if args.parent is not None and os.getppid() != args.parent and args.log:
        # Orphaned: nobody is left to clean up after us.
        with contextlib.suppress(OSError):
            os.unlink(args.log)
    return 0


if __name__ == "__main__":
    sys.exit(main())

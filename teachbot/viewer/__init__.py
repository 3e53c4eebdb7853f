"""3-D views of scenes in the browser (meshcat), or none (`NullViewer`).

``open_viewer()`` starts a meshcat server of its own (stopped on ``close()``, at exit and on
SIGTERM; the server also exits by itself when teachbot is gone) or connects to a running
one, and never raises for viewer trouble: it returns a `NullViewer` whose ``message`` says
why there is no view.  Reference objects are drawn blue, moving objects red, everywhere.
"""

from __future__ import annotations

from collections.abc import Callable

from teachbot.viewer.base import (
    CANDIDATE_OPACITY,
    OBJECT_COLOUR,
    REFERENCE_COLOUR,
    NullViewer,
    Viewer,
)
from teachbot.viewer.server import (
    LOCAL_HOST,
    ViewerUnavailable,
    parse_zmq_url,
    probe,
    start_server,
)

__all__ = [
    "CANDIDATE_OPACITY",
    "OBJECT_COLOUR",
    "REFERENCE_COLOUR",
    "MeshcatViewer",
    "NullViewer",
    "Viewer",
    "open_viewer",
    "parse_zmq_url",
]


def __getattr__(name: str):
    # MeshcatViewer imports meshcat; keep `import teachbot.viewer` working without it.
    if name == "MeshcatViewer":
        from teachbot.viewer.meshcat_viewer import MeshcatViewer

        return MeshcatViewer
    raise AttributeError(name)


def open_viewer(
    enabled: bool = True,
    url: str | None = None,
    notify: Callable[[str], None] | None = None,
    listen: str = LOCAL_HOST,
) -> Viewer:
    """Open a 3-D view, or explain why there is none.

    Parameters
    ----------
    enabled : bool
        ``False`` gives a `NullViewer` at once (``--no-viewer``, tests).
    url : str, optional
        zmq URL of a running meshcat server (``tcp://127.0.0.1:6000``); it is probed first
        and left running on close.  Without it, a server of our own is started.
    notify : callable, optional
        Called once with a one-line message if the view fails later (server gone).
    listen : str
        Address our own server's web page listens on; 127.0.0.1 (this machine only) unless
        the user asks for more (``teachbot view --listen``).

    Returns
    -------
    Viewer
        A `MeshcatViewer` (``.url`` is the page to open), or a `NullViewer` with ``.message``
        saying why: meshcat missing, nothing (or not meshcat) at ``url``, server failed.
    """
    if not enabled:
        return NullViewer("the 3-D view is off")
    from teachbot.viewer.meshcat_viewer import MeshcatViewer, import_meshcat

    try:
        import_meshcat()
    except ImportError as exc:
        return NullViewer(f"meshcat is not installed ({exc}); pip install meshcat")
    server = None
    try:
        if url is not None:
            zmq_url, web_url = url.strip(), probe(url)
        else:
            server = start_server(listen=listen)
            zmq_url, web_url = server.zmq_url, server.web_url
        viewer = MeshcatViewer(zmq_url, web_url, server=server, notify=notify)
    except ViewerUnavailable as exc:
        return NullViewer(str(exc))
    except Exception as exc:  # a meshcat or zmq failure must not take the caller down
        if server is not None:
            server.stop()
        return NullViewer(f"the meshcat viewer failed ({type(exc).__name__}: {exc})")
    if viewer.message is not None:
        message = viewer.message
        viewer.close()
        return NullViewer(message)
    return viewer

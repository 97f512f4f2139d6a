"""Live meshcat servers: starting and stopping them, and the registry of the ones still running.

:func:`start_server` starts a meshcat server (a child process) and returns a
``meshcat.Visualizer`` connected to it; :func:`stop_server` stops it.
:data:`LIVE` lists the servers :func:`synergy_pin.viewer.replay` left running
for a browser, so :func:`synergy_pin.viewer.close` can stop them.
"""

from __future__ import annotations

import warnings
from contextlib import redirect_stdout
from io import StringIO
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    import meshcat

__all__ = ["LIVE", "start_server", "stop_server"]

#: Live servers started by replay(), so close() can stop them.
LIVE: list[Any] = []


def start_server() -> "meshcat.Visualizer":
    """A meshcat server in a child process, and a Visualizer connected to it."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # meshcat 0.3.2 imports zmq.eventloop.ioloop
        try:
            import meshcat
        except ImportError:  # pragma: no cover - declared dependency
            raise ImportError("the browser replay needs meshcat: pip install meshcat") from None

    with redirect_stdout(StringIO()):  # meshcat prints its URL; replay() reports it itself
        return meshcat.Visualizer(zmq_url=None)


def stop_server(vis: Any) -> None:
    """Close the Visualizer's socket and stop its server process."""
    window = getattr(vis, "window", None)
    proc = getattr(window, "server_proc", None)
    sock = getattr(window, "zmq_socket", None)
    if sock is not None:
        try:
            sock.close(linger=0)
        except Exception:  # pragma: no cover - best effort
            pass
    if proc is not None and proc.poll() is None:
        proc.kill()
        try:
            proc.wait(timeout=10)
        except Exception:  # pragma: no cover - best effort
            pass
    for stream in (getattr(proc, "stdout", None), getattr(proc, "stderr", None)):
        if stream is not None:
            stream.close()

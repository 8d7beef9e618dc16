"""The browser app: ``quadsim app`` (choose, tune, fly, compare, download) and the live view
of ``quadsim run --live``.

A Dash page (:mod:`.server`) over the app's logic (:mod:`.session`: scenarios, parameter
forms from the model descriptions, runs, metrics, downloads) and its figures
(:mod:`.figures`). It serves on loopback by default, runs only the project's code, and reads
and writes files only under its folder ``results/app/`` (:data:`.session.APP_DIR`).
Needs the ``app`` extra: ``pip install -e ".[app]"``.
"""

from __future__ import annotations

import logging
import threading
import webbrowser
from typing import Any

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "LiveServer", "serve"]

logger = logging.getLogger("quadsim.app")

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8050


def _quiet_requests() -> None:
    """One log line per HTTP request is noise here (the page polls)."""
    logging.getLogger("werkzeug").setLevel(logging.WARNING)


def serve(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, open_browser: bool = True) -> None:
    """Serve the app until interrupted (Ctrl-C)."""
    from werkzeug.serving import make_server

    from quadsim.app.server import create_app

    _quiet_requests()
    app = create_app()
    server = make_server(host, port, app.server, threaded=True)
    url = f"http://{host}:{server.server_port}/"
    logger.warning("quadsim app at %s (Ctrl-C to stop)", url)
    if open_browser:
        webbrowser.open(url)
    try:
        server.serve_forever()
    finally:
        server.server_close()


class LiveServer:
    """The app served from a thread while this process runs a flight (``quadsim run
    --live``): ``url`` is its live tab; :meth:`close` stops it."""

    def __init__(self, feed: Any, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT) -> None:
        from werkzeug.serving import make_server

        from quadsim.app.server import create_app

        _quiet_requests()
        app = create_app(feed=feed)
        try:
            self.server = make_server(host, port, app.server, threaded=True)
        except OSError:  # the port is taken (an app already serving): any free one
            self.server = make_server(host, 0, app.server, threaded=True)
        self.url = f"http://{host}:{self.server.server_port}/live"
        self.thread = threading.Thread(target=self.server.serve_forever,
                                       name="quadsim-live", daemon=True)
        self.thread.start()

    def open(self) -> bool:
        """Open the live tab in the browser; False if no browser could be started."""
        try:
            return bool(webbrowser.open(self.url))
        except webbrowser.Error:  # no browser here: the URL is in the log
            return False

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()

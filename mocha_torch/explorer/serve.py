"""`explore --serve`: the page on localhost, rebuilt on every request."""

from __future__ import annotations

import html
from http.server import BaseHTTPRequestHandler, HTTPServer  # one request at a time: rendering is not shared
from pathlib import Path

from mocha_torch.explorer.page import build_page

HOST = "127.0.0.1"


def make_server(run_dir: str | Path, port: int = 8000, pictures: bool = True) -> HTTPServer:
    """An HTTP server on 127.0.0.1:`port` (0: any free port) whose every GET of / rebuilds the page of
    `run_dir` from the run's files (pictures already drawn are kept), so later searches show up."""
    cache: dict[str, str] = {}

    class Handler(BaseHTTPRequestHandler):
        def do_GET(self):
            if self.path.split("?")[0] not in ("/", "/index.html", "/explorer.html"):
                self._send(404, "<p>not found: the explorer is at /</p>")
                return
            try:
                self._send(200, build_page(run_dir, pictures, cache))
            except ValueError as e:  # the run is not (or no longer) searched: say so in the page
                self._send(500, f"<p>{html.escape(str(e))}</p>")

        def _send(self, status: int, body: str):
            raw = body.encode()
            self.send_response(status)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(raw)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(raw)

    return HTTPServer((HOST, port), Handler)


def serve(run_dir: str | Path, port: int = 8000, pictures: bool = True) -> None:
    """Serve the page of `run_dir` (`make_server`) until Ctrl-C."""
    server = make_server(run_dir, port, pictures)
    print(f"serving {run_dir} at http://{HOST}:{server.server_port}/ (rebuilt on each request; Ctrl-C stops)",
          flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("stopped")
    finally:
        server.server_close()

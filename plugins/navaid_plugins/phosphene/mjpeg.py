"""Live MJPEG stream of the phosphene images on 127.0.0.1, with a small HTML page to watch it.

Routes: ``/`` the page (an ``<img>`` showing the latest frame, switched to the stream once the page
has loaded, so the page's load completes), ``/stream.mjpg`` the multipart JPEG stream
(``multipart/x-mixed-replace``), ``/frame.jpg`` the latest frame. The server runs on daemon
threads; :meth:`MjpegServer.close` ends open streams and frees the port.
"""

from __future__ import annotations

import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2
import numpy as np

__all__ = ["MjpegServer"]

_BOUNDARY = "navaidframe"

_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>navaid phosphenes</title>
<style>html,body{{margin:0;background:#000;color:#aaa;font:14px sans-serif}}
img{{display:block;margin:0 auto;height:100vh;image-rendering:pixelated}}
p{{position:fixed;top:4px;left:8px;margin:0}}</style></head>
<body><p>navaid · phosphene stream · {mode}</p><img id="stream" src="/frame.jpg" alt="phosphenes">
<script>
// show the latest frame first, then switch to the endless MJPEG stream once the page has loaded
window.addEventListener("load", function () {{
  document.getElementById("stream").src = "/stream.mjpg";
}});
</script></body></html>
"""


class MjpegServer:
    """Serves the latest published image as MJPEG on ``127.0.0.1:port`` (0 = a free port)."""

    def __init__(self, port: int = 8765, quality: int = 85, title: str = ""):
        self.quality = quality
        self._jpeg: bytes | None = None
        self._seq = 0
        self._cond = threading.Condition()
        self._stopping = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, fmt, *args):  # silence per-request logging
                pass

            def do_GET(self):
                if self.path in ("/", "/index.html"):
                    body = _PAGE.format(mode=title).encode()
                    self.send_response(200)
                    self.send_header("Content-Type", "text/html; charset=utf-8")
                    self.send_header("Content-Length", str(len(body)))
                    self.end_headers()
                    self.wfile.write(body)
                elif self.path == "/frame.jpg":
                    jpeg = server.wait_frame(-1, timeout=5.0)[1]
                    if jpeg is None:
                        self.send_error(503, "no frame yet")
                        return
                    self.send_response(200)
                    self.send_header("Content-Type", "image/jpeg")
                    self.send_header("Content-Length", str(len(jpeg)))
                    self.end_headers()
                    self.wfile.write(jpeg)
                elif self.path == "/stream.mjpg":
                    self.send_response(200)
                    self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={_BOUNDARY}")
                    self.send_header("Cache-Control", "no-cache")
                    self.end_headers()
                    seq = -1
                    try:
                        while not server._stopping.is_set():
                            seq, jpeg = server.wait_frame(seq, timeout=0.5)
                            if jpeg is None:
                                continue
                            self.wfile.write(
                                f"--{_BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n".encode()
                                + jpeg
                                + b"\r\n"
                            )
                            self.wfile.flush()
                    except (BrokenPipeError, ConnectionResetError):
                        return
                else:
                    self.send_error(404)

        self._httpd = ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self._httpd.daemon_threads = True
        self.port = self._httpd.server_address[1]
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="phosphene-mjpeg", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def publish(self, image: np.ndarray) -> None:
        """Make ``image`` (H×W gray or H×W×3 RGB uint8) the latest frame."""
        bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
        if not ok:
            return
        with self._cond:
            self._jpeg = buf.tobytes()
            self._seq += 1
            self._cond.notify_all()

    def wait_frame(self, after: int, timeout: float) -> tuple[int, bytes | None]:
        """(sequence number, JPEG) of a frame newer than ``after`` (any frame for −1), waiting up to
        ``timeout`` s; (after, None) on timeout."""
        with self._cond:
            self._cond.wait_for(lambda: self._jpeg is not None and self._seq > after or self._stopping.is_set(), timeout)
            if self._jpeg is None or self._seq <= after:
                return after, None
            return self._seq, self._jpeg

    def close(self) -> None:
        self._stopping.set()
        with self._cond:
            self._cond.notify_all()
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(timeout=2.0)

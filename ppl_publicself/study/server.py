"""The lab server of the human study: serves a built experiment site and stores judgments.

``publicself experiment serve site/ --db study.sqlite [--port 8000]`` runs :class:`LabServer`:

* ``GET /...`` serves the site's files (on ``127.0.0.1`` only: a lab machine, or a tunnel the
  experimenter sets up; nothing is exposed to the network by this program).
* ``GET /api/progress?participant=ID`` answers what is stored for a participant (its trials'
  episode and step, its session events: :mod:`ppl_publicself.study.sessions`), so that a
  reloaded page resumes where it was; ``POST /api/session`` stores a session event (consent,
  comprehension, end questions, the platform's ids, completion). A first consent opens the
  participant's session and answers its token; from then on that participant's writes need the
  token (``X-Session-Token``), so no other page or script can add to a session it did not open.
* ``GET /api/health`` answers ``{"ok": true, "episodes": [...], "n_trials": N}``; the page uses
  it to tell a lab server (post every trial) from a static host or ``file://`` (save a CSV).
* ``POST /api/trials`` takes one trial object or a list of them (see
  :data:`ppl_publicself.study.store.FIELDS`), checks them against the site's manifest, and stores
  them in one transaction before answering ``200 {"stored": n, "repeats": m}``. A bad request
  gets a 4xx with ``{"error": message, "field": ..., "value": ...}`` and stores nothing: 400 for
  malformed JSON, wrong types, values out of range, unknown episode or step; 403 for a request
  from another site (an ``Origin`` other than the server's own: any page a participant visits
  could otherwise post trials); 409 for a trial already stored with another answer; 411 without
  a Content-Length; 413 for a body over :data:`MAX_BODY` bytes (not read); 415 for a body that is
  not UTF-8.

Requests are handled in threads (several participants at once); the store serialises writes. A
connection that sends nothing for :data:`REQUEST_TIMEOUT_S` seconds (a request line, headers or
a body announced longer than what comes) is closed, so a slow or stalled sender never holds a
thread. Only the site's own files are served: no directory listings, nothing a symlink inside
the site points to outside it.
"""

from __future__ import annotations

import json
import os
import sys
import urllib.parse
import threading
from functools import partial
from http import HTTPStatus
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from ..errors import InputError
from ..output import json_text
from .stimuli import load_manifest, steps_by_episode
from .sessions import add_event, check_token, progress, validate_event
from .store import TrialError, TrialStore, validate_trials

__all__ = ["LabServer", "MAX_BODY", "HOST", "REQUEST_TIMEOUT_S"]

HOST = "127.0.0.1"
MAX_BODY = 1_000_000  # bytes of one POST body
DRAIN = 16 * MAX_BODY  # an oversized body up to this is read and dropped before the 413; a larger one is not read
REQUEST_TIMEOUT_S = 30.0  # seconds a connection may stay silent (while a request or its body is awaited)


class _Handler(SimpleHTTPRequestHandler):
    server_version = "publicself-lab/1"
    protocol_version = "HTTP/1.1"

    def __init__(self, *args, lab: "LabServer", **kw):
        self.lab = lab
        self.timeout = lab.request_timeout  # the socket's timeout (StreamRequestHandler.setup)
        super().__init__(*args, directory=str(lab.site), **kw)

    # ------------------------------------------------------------ answers
    def _json(self, status: int, obj: dict, *, close: bool = False) -> None:
        body = (json_text(obj) + "\n").encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        if close:
            self.send_header("Connection", "close")
            self.close_connection = True
        self.end_headers()
        self.wfile.write(body)

    def _refuse(self, status: int, field: str, value, message: str, *, close: bool = False) -> None:
        self._json(status, {"error": message, "field": field, "value": value}, close=close)

    def end_headers(self):
        # a request line that did not parse (send_error before any path) has no ``path``
        path = getattr(self, "path", "/api/")
        if path.startswith("/frames/"):
            # a frame's bytes are fixed by its episode (the folder is the episode's hash): kept, so that
            # frames already loaded still show while the server is briefly away
            self.send_header("Cache-Control", "max-age=3600")
        elif not path.startswith("/api/"):
            self.send_header("Cache-Control", "no-cache")
        super().end_headers()

    def log_message(self, format, *args):  # only failures, on stderr
        if self.lab.verbose:
            super().log_message(format, *args)

    def log_error(self, format, *args):
        super().log_message(format, *args)

    def parse_request(self) -> bool:
        """The request line and headers; behind a reverse proxy that keeps the path prefix
        (``--base-path``), the prefix is taken off (a request outside it is not found)."""
        if not super().parse_request():
            return False
        base = self.lab.base_path
        if base:
            if self.path == base:
                self.path = "/"
            elif self.path.startswith(base + "/") or self.path.startswith(base + "?"):
                self.path = self.path[len(base):]
                if self.path.startswith("?"):
                    self.path = "/" + self.path
            else:
                self.close_connection = True
                self.send_error(HTTPStatus.NOT_FOUND, f"the study is served under {base}/")
                return False
        return True

    # ------------------------------------------------------------ files
    def send_head(self):
        """The site's own files only: a path that resolves outside the site (a symlink) is not found."""
        real = os.path.realpath(self.translate_path(self.path))
        root = str(self.lab.site)
        if real != root and not real.startswith(root + os.sep):
            self.send_error(HTTPStatus.NOT_FOUND, "File not found")
            return None
        return super().send_head()

    def list_directory(self, path):
        """No directory listings (a folder without an index is not found)."""
        self.send_error(HTTPStatus.NOT_FOUND, "File not found")
        return None

    def _foreign_origin(self) -> str | None:
        """The ``Origin`` of a request sent by a page of another site (``None`` for the server's
        own pages and for clients that send no ``Origin``, e.g. scripts on the lab machine)."""
        origin = self.headers.get("Origin")
        if origin is None:
            return None
        host = self.headers.get("Host", "")
        parts = urllib.parse.urlsplit(origin) if origin != "null" else None
        if parts is None or parts.scheme not in ("http", "https") or parts.netloc != host or not host:
            return origin
        return None

    # ------------------------------------------------------------ routes
    def do_GET(self):
        if self.path.split("?", 1)[0] == "/api/health":
            self._json(200, {"ok": True, "service": "publicself-lab", "episodes": sorted(self.lab.episodes),
                             "n_trials": self.lab.store.count()})
        elif self.path.split("?", 1)[0] == "/api/progress":
            query = urllib.parse.parse_qs(urllib.parse.urlsplit(self.path).query)
            who = query.get("participant", [""])
            if len(who) != 1 or not 1 <= len(who[0]) <= 128 or not who[0].isprintable():
                self._refuse(400, "participant", who[:1], "GET /api/progress?participant=ID with one participant id")
                return
            self._json(200, {"ok": True, **progress(self.lab.store, who[0])})
        elif self.path.startswith("/api/"):
            self._refuse(404, "path", self.path, "no such API; use GET /api/health, GET /api/progress, POST "
                         "/api/trials or POST /api/session")
        else:
            super().do_GET()

    def do_HEAD(self):
        if self.path.startswith("/api/"):
            self._refuse(405, "method", "HEAD", "use GET /api/health or POST /api/trials")
        else:
            super().do_HEAD()

    def do_POST(self):
        route = self.path.split("?", 1)[0]
        if route not in ("/api/trials", "/api/session"):
            self._refuse(404, "path", self.path, "POST trials to /api/trials, session events to /api/session",
                         close=True)
            return
        foreign = self._foreign_origin()
        if foreign is not None:
            self._refuse(403, "Origin", foreign[:100], "trials are taken from the study's own pages only (same "
                         "origin); nothing was stored", close=True)
            return
        length = self.headers.get("Content-Length")
        if self.headers.get("Transfer-Encoding") or length is None:
            self._refuse(411, "Content-Length", length, "send the body with a Content-Length header", close=True)
            return
        try:
            n = int(length)
            if n < 0:
                raise ValueError
        except ValueError:
            self._refuse(400, "Content-Length", length, "a whole number of bytes", close=True)
            return
        if n > MAX_BODY:  # refused unparsed; a body up to DRAIN bytes is read off first so the client hears why
            if n <= DRAIN:
                left = n
                while left > 0:
                    chunk = self.rfile.read(min(left, 65536))
                    if not chunk:
                        break
                    left -= len(chunk)
            self._refuse(413, "body", f"{n} bytes", f"at most {MAX_BODY:,} bytes per request; send fewer trials "
                         "per request", close=True)
            return
        raw = self.rfile.read(n)
        if len(raw) != n:
            self._refuse(400, "body", f"{len(raw)} of {n} bytes", "the body ended early; send it whole", close=True)
            return
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            self._refuse(415, "body", "not UTF-8", "send the trials as JSON text in UTF-8")
            return
        try:
            body = json.loads(text, parse_constant=_no_constant)
        except (json.JSONDecodeError, ValueError) as e:
            self._refuse(400, "body", text[:60], f"not valid JSON ({e}); send one trial object or a list of them")
            return
        except RecursionError:
            self._refuse(400, "body", text[:60], "nested too deeply; send one trial object or a list of them")
            return
        try:
            token = self.headers.get("X-Session-Token")
            if route == "/api/session":
                ev = validate_event(body)
                check_token(self.lab.store, [ev["participant"]], token)
                result = add_event(self.lab.store, ev)
            else:
                trials = validate_trials(body, self.lab.episodes, self.lab.practice)
                check_token(self.lab.store, [t["participant"] for t in trials], token)
                result = self.lab.store.add(trials)
        except TrialError as e:
            self._refuse(e.status, e.field, _jsonable(e.value), str(e))
            return
        except Exception as e:  # the database failed: say so, never pretend it stored anything
            self.log_error("storing trials failed: %s", e)
            self._refuse(500, "database", type(e).__name__, f"the trials were not stored ({e}); send them again")
            return
        self._json(200, {"ok": True, **result})

    def do_OPTIONS(self):
        self._refuse(405, "method", "OPTIONS", "the API takes same-origin requests only")


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def _jsonable(v):
    try:
        json.dumps(v)
        return v
    except (TypeError, ValueError):
        return repr(v)


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True
    request_queue_size = 128  # the listen backlog (socketserver's 5 resets connections when many arrive at once)

    def __init__(self, *args, **kw):
        self._open: set = set()  # the connections being served (kept-alive ones included)
        self._open_lock = threading.Lock()
        super().__init__(*args, **kw)

    def process_request(self, request, client_address):
        with self._open_lock:
            self._open.add(request)
        super().process_request(request, client_address)

    def shutdown_request(self, request):
        with self._open_lock:
            self._open.discard(request)
        super().shutdown_request(request)

    def close_connections(self) -> None:
        """End every connection still open (a browser's kept-alive one would otherwise go on being
        served by a handler of this stopped server, on its closed database)."""
        import socket

        with self._open_lock:
            conns, self._open = list(self._open), set()
        for c in conns:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def handle_error(self, request, client_address):
        """A browser that drops a kept-alive connection is no error; anything else is printed."""
        if isinstance(sys.exc_info()[1], (ConnectionResetError, BrokenPipeError, TimeoutError)):
            return
        super().handle_error(request, client_address)


class LabServer:
    """Serve ``site`` (a folder written by ``publicself experiment build``) on 127.0.0.1 and store
    trials in SQLite file ``db``. ``port=0`` picks a free port (see :attr:`port`, :attr:`url`);
    ``request_timeout`` is how long a connection may stay silent before it is closed;
    ``base_path`` is the path prefix a reverse proxy keeps (e.g. ``/robot-study``)."""

    def __init__(self, site: str | Path, db: str | Path, port: int = 8000, *, verbose: bool = False,
                 request_timeout: float = REQUEST_TIMEOUT_S, base_path: str = ""):
        import re

        if base_path and (not re.match(r"^(/[A-Za-z0-9._~-]+)+$", base_path)
                          or any(part in (".", "..") for part in base_path.split("/"))):
            raise InputError("--base-path", base_path, "the path the proxy serves the study under, e.g. /robot-study "
                             "(a leading /, no trailing /; letters, digits, '.', '_', '~', '-')")
        self.base_path = base_path
        self.site = Path(site).resolve()
        self.request_timeout = float(request_timeout)
        self.manifest = load_manifest(site, "site")
        self.episodes, self.practice = steps_by_episode(self.manifest)
        dbp = Path(db).resolve()
        if dbp == self.site or self.site in dbp.parents:
            raise InputError("--db", str(db), "lies inside the site folder, which is served to participants; "
                             "keep the database outside it (e.g. --db study.sqlite next to the site)")
        self.store = TrialStore(db)
        self.verbose = verbose
        try:
            self.httpd = _Server((HOST, port), partial(_Handler, lab=self))
        except OSError as e:
            self.store.close()
            raise InputError("--port", port, f"cannot listen on {HOST}:{port} ({e.strerror or e}); use another "
                             "port, or --port 0 for a free one") from None
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return self.httpd.server_address[1]

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}{self.base_path}/"

    def serve_forever(self) -> None:
        """Serve until :meth:`shutdown` (or Ctrl-C in the caller)."""
        self.httpd.serve_forever(poll_interval=0.2)

    def start(self) -> "LabServer":
        """Serve in a background thread (for tests and notebooks); returns ``self``."""
        self._thread = threading.Thread(target=self.serve_forever, name="publicself-lab", daemon=True)
        self._thread.start()
        return self

    def shutdown(self) -> None:
        """Stop serving, end the open connections, close the socket and the database."""
        if self._thread is not None:
            self.httpd.shutdown()
            self._thread.join(10)
        self.httpd.server_close()
        self.httpd.close_connections()
        self.store.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.shutdown()


def serve(site, db, port: int = 8000, *, out=sys.stdout, base_path: str = "") -> None:
    """Run a :class:`LabServer` in the foreground, printing its URL first; Ctrl-C stops it cleanly."""
    lab = LabServer(site, db, port, base_path=base_path)
    try:
        print(f"serving {site} at {lab.url} (trials into {db}; {len(lab.episodes)} episodes, "
              f"{sum(lab.episodes.values())} trials per participant); Ctrl-C stops", file=out, flush=True)
        lab.serve_forever()
    except KeyboardInterrupt:
        print("stopped; every acknowledged trial is in the database", file=out, flush=True)
    finally:
        lab.httpd.server_close()
        lab.httpd.close_connections()
        lab.store.close()

"""Calling the app in-process, as an ASGI server would, and counting the body bytes it pulls.

``call(app, "POST", "/api/edit", query={"id": sid}, body=...)`` runs one request through the whole app
(the guard, the routes) on a fresh event loop and returns a :class:`Reply`.  ``body`` is bytes or an
iterable of chunks (a generator is pulled lazily: :attr:`Reply.pulled` is what the app read of it).
By default the request is the page's: ``Host: 127.0.0.1:PORT`` and the secret in the app's cookie.
"""

from __future__ import annotations

import asyncio
import json
from dataclasses import dataclass
from urllib.parse import urlencode

from qsslap.app import guard


@dataclass
class Reply:
    status: int
    headers: list  # (name, value) in order, names in lower case
    body: bytes
    pulled: int  #: body bytes the app pulled from the request

    def header(self, name: str) -> str | None:
        return next((v for k, v in self.headers if k == name.lower()), None)

    def json(self):
        assert (self.header("content-type") or "").startswith("application/json"), self.headers
        return json.loads(self.body)


def chunks(total: int, size: int = 16 * 2**10, fill: bytes = b" "):
    """``total`` bytes of ``fill`` in chunks of ``size``, made as they are pulled."""
    block = fill * size
    while total > 0:
        n = min(size, total)
        total -= n
        yield block[:n]


def call(app, method: str, path: str, *, query=None, body=b"", headers=None, host=None, auth="cookie",
         content_length=True) -> Reply:
    """One request to ``app``.  ``auth``: "cookie" (the page's way), "header", None (no secret) or a string
    (that wrong secret in the cookie).  ``content_length``: send it (bytes bodies only), or a number to
    declare."""
    port, token = app.state.port, app.state.token
    hdrs = [("host", f"127.0.0.1:{port}" if host is None else host)]
    if auth == "cookie":
        hdrs.append(("cookie", f"{guard.cookie_name(port)}={token}"))
    elif auth == "header":
        hdrs.append((guard.TOKEN_HEADER, token))
    elif auth is not None:
        hdrs.append(("cookie", f"{guard.cookie_name(port)}={auth}"))
    if isinstance(body, (bytes, bytearray)):
        if content_length is True:
            hdrs.append(("content-length", str(len(body))))
        body = [bytes(body)]
    if content_length not in (True, False, None):
        hdrs.append(("content-length", str(content_length)))
    hdrs += list((headers or {}).items())
    qs = urlencode(query or {})
    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": method, "scheme": "http",
             "path": path, "raw_path": path.encode(), "query_string": qs.encode(), "root_path": "",
             "headers": [(k.lower().encode("latin-1"), v.encode("latin-1")) for k, v in hdrs],
             "client": ("127.0.0.1", 50000), "server": ("127.0.0.1", port)}
    return asyncio.run(_run(app, scope, iter(body)))


async def _run(app, scope, body) -> Reply:
    pulled = 0
    done = False
    out = {"status": None, "headers": [], "body": bytearray()}

    async def receive():
        nonlocal pulled, done
        if done:
            await asyncio.sleep(3600)  # as a server: nothing more until the client goes
        chunk = next(body, None)
        if chunk is None:
            done = True
            return {"type": "http.request", "body": b"", "more_body": False}
        pulled += len(chunk)
        return {"type": "http.request", "body": chunk, "more_body": True}

    async def send(message):
        if message["type"] == "http.response.start":
            out["status"] = message["status"]
            out["headers"] = [(k.decode("latin-1").lower(), v.decode("latin-1")) for k, v in message["headers"]]
        elif message["type"] == "http.response.body":
            out["body"] += message.get("body", b"")

    await app(scope, receive, send)
    return Reply(out["status"], out["headers"], bytes(out["body"]), pulled)

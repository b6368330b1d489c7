"""The app's defences, free of its routes: who may talk to it, how much it reads, what it accepts.

* :class:`Guard` (an ASGI middleware, outermost): the ``Host`` header must be an address the app serves
  (``127.0.0.1:PORT``, ``localhost:PORT``), else 403 (a DNS-rebinding page names its own host); an
  ``Origin`` header, or without one a ``Referer``, must be the app's own origin, else 403; every request
  but the favicon must carry the per-launch secret (the printed URL's ``?token=`` on ``/``, then the
  HttpOnly, SameSite=Strict cookie the page gets, or an ``X-Qsslap-Token`` header), compared in constant
  time, else 403; a ``Sec-Fetch-Site`` other than ``same-origin``/``none`` is refused where the secret
  came from the cookie; a ``Content-Length`` above the route's limit is answered 413 before any byte of
  the body is read.
* :func:`read_body` reads a body while counting it and stops with 413 once it passes its limit (so at
  most the limit plus one chunk of the server's is ever held); :func:`parse_json` parses with bounds on
  depth, number literals, integers and strings.
* :class:`Refusal` is every refusal: a 4xx JSON reply ``{"ok": false, "errors": {field: "field: ..."}}``
  naming the field, never a traceback, never a server path (:func:`scrub` removes the app's folder).
"""

from __future__ import annotations

import hmac
import json
import math
import unicodedata
from urllib.parse import parse_qs, quote, urlsplit

#: largest JSON request body (``/api/session``, ``/api/edit``, ``/api/choose``) [bytes]: an edit is a few
#: hundred bytes, the longest (every key of a vehicle at once, as text) a few kB
MAX_JSON_BODY_BYTES = 256 * 2**10
#: largest uploaded file (``/api/upload``, a vehicle or a track) [bytes]: the bundled endurance track is
#: 30 kB, a GPS-derived track of a few thousand stations a few hundred kB
MAX_UPLOAD_BYTES = 8 * 2**20
#: deepest nesting of a JSON request (the app's own requests are 3 deep)
MAX_JSON_DEPTH = 32
#: largest integer in a JSON request (beyond it a float no longer holds every integer)
MAX_JSON_INT = 2**53
#: longest number literal in a JSON request [characters]
MAX_NUMBER_CHARS = 64
#: longest string in a JSON request [characters] (a whole array typed as text fits easily)
MAX_STRING_CHARS = 4096
#: longest name (a file name, a car's label, a track's name) [characters]
MAX_NAME_CHARS = 255

#: the cookie that carries the secret (the port is part of its name: cookies are not kept apart by port)
COOKIE_PREFIX = "qsslap-token-"
TOKEN_HEADER = "x-qsslap-token"


class Refusal(Exception):
    """A request refused: ``status`` (4xx), the ``field`` at fault and the ``problem``."""

    def __init__(self, status: int, field: str, problem: str):
        super().__init__(f"{field}: {problem}")
        self.status, self.field, self.problem = status, field, problem

    def response(self, close: bool = True):
        from starlette.responses import JSONResponse

        headers = {"connection": "close"} if close else None  # a body left unread is not read on
        return JSONResponse({"ok": False, "errors": {self.field: f"{self.field}: {self.problem}"}},
                            status_code=self.status, headers=headers)


def shown(value, limit: int = 60) -> str:
    """``value`` for a message: its repr, cut to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 4] + "...'"


def scrub(text: str, *folders) -> str:
    """``text`` with every server folder in ``folders`` (and the rest of such a path) taken out."""
    for folder in folders:
        if not folder:
            continue
        folder = str(folder)
        while folder in text:
            start = text.index(folder)
            end = start + len(folder)
            while end < len(text) and not text[end].isspace() and text[end] not in "'\":,)":
                end += 1
            text = text[:start] + "<upload>" + text[end:]
    return text


def allowed_hosts(port: int) -> frozenset[str]:
    """The ``Host`` values the app answers to (it listens on 127.0.0.1 only)."""
    hosts = {f"127.0.0.1:{port}", f"localhost:{port}"}
    if port == 80:
        hosts |= {"127.0.0.1", "localhost"}
    return frozenset(hosts)


def cookie_name(port: int) -> str:
    return f"{COOKIE_PREFIX}{port}"


def _same(candidate: str | None, token: bytes) -> bool:
    if not candidate:
        return False
    return hmac.compare_digest(candidate.encode("utf-8", "surrogateescape"), token)


class Guard:
    """ASGI middleware: Host, Origin/Referer, Sec-Fetch-Site and the secret, and the declared body size."""

    def __init__(self, app, *, port: int, token: str, limits: dict | None = None):
        self.app = app
        self.hosts = allowed_hosts(port)
        self.origins = frozenset(f"http://{h}" for h in self.hosts)
        self.token = token.encode("ascii")
        self.cookie = cookie_name(port)
        self.limits = dict(limits or {})  #: path -> largest body [bytes]; others MAX_JSON_BODY_BYTES

    async def __call__(self, scope, receive, send):
        if scope["type"] == "lifespan":
            return await self.app(scope, receive, send)
        if scope["type"] != "http":  # no websockets
            await send({"type": "websocket.close", "code": 1008})
            return
        try:
            self.check(scope)
        except Refusal as refusal:
            return await refusal.response()(scope, receive, send)
        return await self.app(scope, receive, send)

    def check(self, scope) -> None:
        headers: dict[str, list[str]] = {}
        for k, v in scope.get("headers") or ():
            headers.setdefault(k.decode("latin-1").lower(), []).append(v.decode("latin-1"))

        def one(name):
            values = headers.get(name)
            if values is None:
                return None
            if len(values) != 1:
                raise Refusal(400, name, "given more than once")
            return values[0]

        host = (one("host") or "").lower()
        if host not in self.hosts:
            raise Refusal(403, "host", f"this app answers only to {' and '.join(sorted(self.hosts))}, not "
                                       f"{shown(host)} (open the URL qsslap app printed)")
        origin = one("origin")
        if origin is not None:
            if origin.lower() not in self.origins:
                raise Refusal(403, "origin", f"{shown(origin)} is not this app's origin")
        else:
            referer = one("referer")
            if referer is not None:
                parts = urlsplit(referer)
                if f"{parts.scheme}://{parts.netloc}".lower() not in self.origins:
                    raise Refusal(403, "referer", f"{shown(referer[:80])} is not a page of this app")
        path = scope.get("path", "")
        if path != "/favicon.ico":
            self._check_token(scope, one, path)
        length = one("content-length")
        if length is not None:
            limit = self.limits.get(path, MAX_JSON_BODY_BYTES)
            if not length.isdigit() or len(length) > 19:
                raise Refusal(400, "content-length", f"must be a number of bytes, got {shown(length)}")
            if int(length) > limit:
                raise Refusal(413, "body", f"{int(length)} bytes is more than this request may send "
                                           f"({limit_text(limit)})")

    def _check_token(self, scope, one, path) -> None:
        if path == "/":
            query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
            given = query.get("token")
            if given:
                if len(given) == 1 and _same(given[0], self.token):
                    return  # the printed URL: the secret itself, from wherever it was opened
                raise Refusal(403, "token", "wrong token (open the URL qsslap app printed)")
        if _same(one(TOKEN_HEADER), self.token):
            return
        from starlette.requests import cookie_parser

        cookies = cookie_parser(one("cookie") or "")
        if not _same(cookies.get(self.cookie), self.token):
            raise Refusal(403, "token", "missing or wrong token (open the URL qsslap app printed, "
                                        "http://127.0.0.1:PORT/?token=...)")
        site = one("sec-fetch-site")
        if site is not None and site not in ("same-origin", "none"):
            raise Refusal(403, "sec-fetch-site", f"a request from another site ({shown(site)}) is refused")


def limit_text(n: int) -> str:
    if n >= 2**20 and n % 2**20 == 0:
        return f"{n // 2**20} MiB"
    if n >= 2**10 and n % 2**10 == 0:
        return f"{n // 2**10} KiB"
    return f"{n} bytes"


async def read_body(request, limit: int) -> bytes:
    """The body of ``request``, read chunk by chunk; :class:`Refusal` 413 as soon as it passes ``limit``
    (the rest is never read: the reply closes the connection)."""
    buf = bytearray()
    async for chunk in request.stream():
        buf += chunk
        if len(buf) > limit:
            raise Refusal(413, "body", f"more than this request may send ({limit_text(limit)})")
    return bytes(buf)


# ----------------------------------------------------------------------------- bounded JSON

def _int(text: str) -> int:
    if len(text.lstrip("-")) > 16 or abs(int(text)) > MAX_JSON_INT:
        raise Refusal(400, "body", f"integer {shown(text, 30)} is beyond +-2**53")
    return int(text)


def _float(text: str) -> float:
    if len(text) > MAX_NUMBER_CHARS:
        raise Refusal(400, "body", f"number literal longer than {MAX_NUMBER_CHARS} characters")
    value = float(text)
    if not math.isfinite(value):
        raise Refusal(400, "body", f"number {shown(text, 30)} is out of range")
    return value


def _constant(text: str):
    raise Refusal(400, "body", f"{text} is not a JSON number")


def _child(where: str, key: str) -> str:
    """The field name of ``key`` inside ``where`` (``changes.mass_kg``); an odd key keeps its parent's."""
    if len(key) > 64 or not key.replace(".", "").replace("_", "").isalnum() or len(where) > 128:
        return where
    return key if where == "body" else f"{where}.{key}"


def parse_json(body: bytes):
    """A JSON request body (empty: ``{}``) parsed within the bounds above, else :class:`Refusal` 400."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError:
        raise Refusal(400, "body", "is not UTF-8 text") from None
    if not text.strip():
        return {}
    try:
        doc = json.loads(text, parse_int=_int, parse_float=_float, parse_constant=_constant)
    except RecursionError:
        raise Refusal(400, "body", f"JSON nested deeper than {MAX_JSON_DEPTH} levels") from None
    except json.JSONDecodeError as exc:
        raise Refusal(400, "body", f"not valid JSON ({exc.msg}, line {exc.lineno} column {exc.colno})") from None
    stack = [(doc, 1, "body")]
    while stack:
        value, depth, where = stack.pop()
        if isinstance(value, (dict, list)):
            if depth > MAX_JSON_DEPTH:
                raise Refusal(400, "body", f"JSON nested deeper than {MAX_JSON_DEPTH} levels")
            if isinstance(value, dict):
                for k, v in value.items():
                    if len(k) > MAX_STRING_CHARS:
                        raise Refusal(400, where, f"a key longer than {MAX_STRING_CHARS} characters")
                    stack.append((v, depth + 1, _child(where, k)))
            else:
                stack.extend((v, depth + 1, where) for v in value)
        elif isinstance(value, str) and len(value) > MAX_STRING_CHARS:
            raise Refusal(400, where, f"longer than {MAX_STRING_CHARS} characters ({len(value)})")
    return doc


# ----------------------------------------------------------------------------- names

def check_name(value, field: str, *, suffixes=None) -> str:
    """A name from a request (a file name, a label) or :class:`Refusal` 400 naming ``field``: a string of
    1 to MAX_NAME_CHARS characters, no control character (NUL, CR, LF ...), no ``/`` or ``\\``, not ``.``
    or ``..``; with ``suffixes`` its extension (lower case) must be one of them."""
    if not isinstance(value, str):
        raise Refusal(400, field, f"must be a text, got {type(value).__name__}")
    if not value:
        raise Refusal(400, field, "is empty")
    if len(value) > MAX_NAME_CHARS:
        raise Refusal(400, field, f"longer than {MAX_NAME_CHARS} characters ({len(value)})")
    if any(unicodedata.category(c).startswith("C") for c in value):
        raise Refusal(400, field, f"has a control character: {shown(value)}")
    if "/" in value or "\\" in value or value.strip() in (".", ".."):
        raise Refusal(400, field, f"must be a plain file name, not a path: {shown(value)}")
    if suffixes is not None:
        dot = value.rfind(".")
        ext = value[dot:].lower() if dot > 0 else ""
        if ext not in suffixes:
            raise Refusal(422, field, f"unknown file type {shown(ext or value)} (expected "
                                      f"{' or '.join(suffixes)})")
    return value


def content_disposition(name: str) -> str:
    """``attachment`` with ``name`` made safe (RFC 6266): an ASCII ``filename`` fallback of letters, digits,
    ``._-`` and ``filename*`` with the UTF-8 name percent-encoded; control characters and path separators
    removed."""
    clean = "".join(c for c in name if not unicodedata.category(c).startswith("C") and c not in '/\\"')
    clean = clean.strip().strip(".") or "vehicle"
    clean = clean[:MAX_NAME_CHARS]
    ascii_ = "".join(c if c.isascii() and (c.isalnum() or c in "._-") else "_" for c in clean)
    return f"attachment; filename=\"{ascii_}\"; filename*=UTF-8''{quote(clean, safe='')}"

"""The app's live sessions: at most N at once, each freed after T idle, each with its own folder.

A browser tab opens a session (``POST /api/session``); :class:`Sessions` keeps at most
:data:`MAX_SESSIONS` of them.  A session unused for :data:`IDLE_S` expires; when one more is opened
than the store holds, the one idle longest is dropped.  Dropping a session frees its memory (its cars,
tracks and runs) and removes its folder (the files uploaded from that tab).  The clock is injected, so
tests move time on without sleeping.
"""

from __future__ import annotations

import secrets
import shutil
import tempfile
import threading
import time
from collections import OrderedDict
from pathlib import Path

from .guard import Refusal

#: sessions alive at once (a tab each; each holds its cars, tracks and two runs of four events, ~4 MB)
MAX_SESSIONS = 16
#: a session unused this long is freed [s]
IDLE_S = 30 * 60.0
#: files one session may upload (a name uploaded again replaces the file, and counts once)
MAX_SESSION_UPLOADS = 32
#: bytes one session may keep uploaded [bytes]
MAX_SESSION_UPLOAD_BYTES = 32 * 2**20
#: how far an edit's sequence number may run ahead of the newest the tab has seen (the page's numbers
#: grow by one per edit, so a few in flight; a number far ahead would make every later edit stale)
MAX_SEQ_AHEAD = 1000


class Tab:
    """One tab's session, with a lock (one run at a time), the newest edit number seen, its track choices
    (the shared ones and its own uploads), its folder and what it uploaded (name -> bytes)."""

    def __init__(self, session, folder: Path, offered: dict):
        self.session = session
        self.lock = threading.Lock()
        self.latest = 0
        self.folder = folder
        self.offered = {e: dict(v) for e, v in offered.items()}
        self.uploads: dict[str, int] = {}
        self.used = 0.0

    def reserve_upload(self, key: str, size: int) -> None:
        """Count an upload of ``size`` bytes under ``key`` against the session's budget, or Refusal 413."""
        others = {k: v for k, v in self.uploads.items() if k != key}
        if len(others) + 1 > MAX_SESSION_UPLOADS:
            raise Refusal(413, "upload", f"this tab has uploaded {len(others)} files, the most one session "
                                         "keeps (reload the page for a new session)")
        if sum(others.values()) + size > MAX_SESSION_UPLOAD_BYTES:
            raise Refusal(413, "upload", f"this tab's uploads would pass {MAX_SESSION_UPLOAD_BYTES // 2**20} MiB "
                                         "(reload the page for a new session)")
        self.uploads[key] = size


class Sessions:
    """Live tabs by id; at most ``max_sessions``, each dropped after ``idle_s`` unused (``clock``: seconds)."""

    def __init__(self, root, max_sessions: int = MAX_SESSIONS, idle_s: float = IDLE_S, clock=time.monotonic):
        self.root = Path(root)
        self.max_sessions = int(max_sessions)
        self.idle_s = float(idle_s)
        self.clock = clock
        self._tabs: OrderedDict[str, Tab] = OrderedDict()  # least recently used first
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._tabs)

    def __contains__(self, sid) -> bool:
        return sid in self._tabs

    def ids(self) -> list[str]:
        return list(self._tabs)

    def add(self, session, offered: dict) -> tuple[str, Tab]:
        """A new tab for ``session``: (id, Tab); the idle ones expired first, then the one idle longest
        dropped if the store is full (Refusal 429 if every one is busy running)."""
        folder = Path(tempfile.mkdtemp(prefix="session-", dir=self.root))
        tab = Tab(session, folder, offered)
        sid = secrets.token_urlsafe(12)
        with self._lock:
            self._expire()
            while len(self._tabs) >= self.max_sessions:
                idle = next((k for k, t in self._tabs.items() if not t.lock.locked()), None)
                if idle is None:
                    shutil.rmtree(folder, ignore_errors=True)
                    raise Refusal(429, "session", f"{self.max_sessions} sessions are busy; try again")
                self._drop(idle)
            tab.used = self.clock()
            self._tabs[sid] = tab
        return sid, tab

    def get(self, sid) -> Tab:
        """The tab ``sid`` (its idle time reset), or Refusal: 400 without an id, 404 for an unknown one."""
        if not sid:
            raise Refusal(400, "session", "no session id (id=...) given (reload the page)")
        with self._lock:
            self._expire()
            tab = self._tabs.get(sid)
            if tab is None:
                raise Refusal(404, "session", "unknown session (reload the page)")
            tab.used = self.clock()
            self._tabs.move_to_end(sid)
            return tab

    def expire(self) -> list[str]:
        """Drop the sessions idle longer than ``idle_s``; their ids."""
        with self._lock:
            return self._expire()

    def _expire(self) -> list[str]:
        now = self.clock()
        gone = [k for k, t in self._tabs.items() if now - t.used > self.idle_s and not t.lock.locked()]
        for k in gone:
            self._drop(k)
        return gone

    def _drop(self, sid) -> None:
        tab = self._tabs.pop(sid)  # the last reference the app keeps: its cars, tracks and runs go with it
        shutil.rmtree(tab.folder, ignore_errors=True)

    def close(self) -> None:
        """Drop every session."""
        with self._lock:
            for k in list(self._tabs):
                self._drop(k)

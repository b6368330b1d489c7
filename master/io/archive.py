"""The one safe way to unpack an archive (an SSP, an FMU, the FMU cache), and the XML found in one.

:func:`unpack` extracts a zip into a folder that does not exist yet; :func:`scan` runs the same checks
without writing (for an archive another program unpacks itself: libcosim and ecos unpack an SSP's
FMUs).  Both refuse, with an :class:`InputError` naming the archive and the entry:

* an archive file that is not a regular file or is larger than ``limits.archive_bytes`` (checked
  before it is opened), or not a readable zip;
* more than ``limits.entries`` entries;
* an entry name that is absolute, has a drive letter or a ``:``, a backslash, a NUL or a ``..`` part,
  or that names the same path as another entry (``a//b`` and ``a/./b`` are normalised to ``a/b``);
* an entry whose mode (the zip's external attributes) marks a symbolic link, a device, a FIFO or a
  socket; an encrypted entry; a compression method other than stored and deflate (the two the FMI
  standard allows);
* more than ``limits.total_bytes`` written in all, an entry that inflates past
  ``limits.ratio`` times the compressed bytes read so far (plus ``limits.ratio_slack_bytes``), or
  past its declared size, or whose CRC does not match.

The caps count the bytes actually inflated, while streaming (the sizes an archive declares are not
trusted).  :func:`unpack` writes into a fresh ``mkdtemp`` beside the target (files created with
O_EXCL, no link followed) and renames it to the target when complete: a refused or failed
extraction leaves nothing behind.

:func:`parse_xml` parses the XML of an archive entry (a modelDescription, an SSD, an SSV) with a
document type declaration refused (no entities: no XXE, no entity bomb), its size bounded first.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import stat
import struct
import tempfile
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET
from xml.parsers import expat

from qsslap_vehicle.errors import InputError

MiB = 2**20


@dataclass(frozen=True)
class Limits:
    """The caps of one kind of archive (bytes, entries, inflated bytes per compressed byte)."""

    archive_bytes: int  #: the archive file itself, checked before it is opened
    total_bytes: int  #: all entries together, as inflated
    entries: int  #: entries in the archive (folders included)
    ratio: float  #: inflated bytes per compressed byte read, per entry ...
    ratio_slack_bytes: int = 1 * MiB  #: ... past this many inflated bytes (a small, very regular file is fine)


#: an FMU: QSSVehicle.fmu is about 0.2 MB (0.6 MB unpacked); third-party FMUs with solvers and tables run
#: to a few hundred MB; deflate itself cannot exceed about 1,032:1, text and binaries compress 3-20:1
FMU_LIMITS = Limits(archive_bytes=256 * MiB, total_bytes=512 * MiB, entries=10_000, ratio=200.0)
#: an SSP archive: two FMUs (stored compressed inside it), a parameter set, the profile; qsslap's are about 0.3 MB
SSP_LIMITS = Limits(archive_bytes=512 * MiB, total_bytes=1024 * MiB, entries=10_000, ratio=200.0)

#: XML read from an archive (a modelDescription, an SSD, an SSV) larger than this is refused unparsed
MAX_XML_BYTES = 64 * MiB

_CHUNK = 64 * 1024
_LOCAL_HEADER = struct.Struct("<4s2B4HL2L2H")  # the zip local file header (as zipfile reads it)
_LOCAL_MAGIC = b"PK\003\004"
_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate"}
_DRIVE = re.compile(r"^[A-Za-z]:")
_CREATE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)


def entry_path(archive, name: str) -> str:
    """The normalised relative path of the entry ``name`` (``a/./b//c`` -> ``a/b/c``), or InputError where it
    could leave the folder it is unpacked into (absolute, a drive letter or ``:``, a backslash, ``..``, NUL)."""
    def refuse(why):
        raise InputError(archive, _shown(name), f"entry name refused: {why}")

    if "\0" in name:
        refuse("it holds a NUL character")
    if "\\" in name:
        refuse("it holds a backslash (zip entry names use forward slashes)")
    if name.startswith("/"):
        refuse("it is an absolute path")
    if _DRIVE.match(name) or ":" in name:
        refuse("it holds a drive letter or a ':'")
    parts = [p for p in name.split("/") if p not in ("", ".")]
    if ".." in parts:
        refuse("it has a '..' part (it would leave the folder)")
    if not parts:
        refuse("it names no file")
    if any(len(p.encode("utf-8", "surrogateescape")) > 255 for p in parts) or len(name) > 4096:
        refuse("it is too long")
    return "/".join(parts)


def _shown(name: str) -> str:
    """An entry name as an error shows it (one line, bounded)."""
    text = name.encode("unicode_escape").decode("ascii")
    return text if len(text) <= 200 else text[:200] + "..."


def _kind(info: zipfile.ZipInfo) -> str | None:
    """What the entry's mode says it is where that is not a file or a folder (a link, a device ...), else None."""
    mode = info.external_attr >> 16
    if not mode or stat.S_ISREG(mode) or stat.S_ISDIR(mode) or stat.S_IFMT(mode) == 0:
        return None
    for test, what in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return f"a file of mode {mode:o}"


def check_archive_file(archive, limits: Limits) -> Path:
    """``archive`` as a Path: a regular file no larger than ``limits.archive_bytes``, else InputError."""
    archive = Path(archive)
    try:
        st = os.stat(archive)
    except OSError as exc:
        raise InputError(archive, None, f"cannot read the archive ({exc.strerror or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(archive, None, "is not a regular file (an archive is a zip file)")
    if st.st_size > limits.archive_bytes:
        raise InputError(archive, None, f"is {st.st_size:,} bytes, more than the {limits.archive_bytes:,} an archive "
                                        "may have")
    return archive


def _plan(archive: Path, z: zipfile.ZipFile, limits: Limits) -> list[tuple[zipfile.ZipInfo, str, bool]]:
    """(entry, normalised path, is a folder) of every entry, or InputError (names, kinds, count, duplicates)."""
    infos = z.infolist()
    if len(infos) > limits.entries:
        raise InputError(archive, None, f"has {len(infos):,} entries, more than the {limits.entries:,} an archive "
                                        "may have")
    plan, seen = [], {}
    for info in infos:
        rel = entry_path(archive, info.filename)
        what = _kind(info)
        if what is not None:
            raise InputError(archive, _shown(info.filename), f"entry refused: it is {what} (only files and folders "
                                                             "are unpacked)")
        is_dir = info.filename.endswith("/")
        if not is_dir:
            if info.flag_bits & 0x1:
                raise InputError(archive, _shown(info.filename), "entry refused: it is encrypted")
            if info.compress_type not in _METHODS:
                raise InputError(archive, _shown(info.filename), f"entry refused: compression method "
                                 f"{info.compress_type} (only stored and deflate are allowed)")
        other = seen.get(rel)
        if other is not None and not (is_dir and other):
            raise InputError(archive, _shown(info.filename), f"entry refused: it names the same path as another "
                                                             f"entry ({rel})")
        seen[rel] = is_dir
        plan.append((info, rel, is_dir))
    files = {rel for _, rel, d in plan if not d}
    for _, rel, _ in plan:  # a file that is also a folder of another entry
        parent = rel.rpartition("/")[0]
        while parent:
            if parent in files:
                raise InputError(archive, _shown(parent), f"entry refused: it is a file and the folder of {rel}")
            parent = parent.rpartition("/")[0]
    return plan


def _stream(archive: Path, z: zipfile.ZipFile, info: zipfile.ZipInfo, limits: Limits, budget: list):
    """The inflated bytes of ``info`` in chunks, the caps checked on what is produced: ``budget[0]`` is what is
    left of ``limits.total_bytes`` (decreased here)."""
    entry = _shown(info.filename)
    fp = z.fp
    fp.seek(info.header_offset)
    header = fp.read(_LOCAL_HEADER.size)
    if len(header) != _LOCAL_HEADER.size or header[:4] != _LOCAL_MAGIC:
        raise InputError(archive, entry, "entry refused: bad local header (a damaged zip)")
    fields = _LOCAL_HEADER.unpack(header)
    fp.seek(fields[10] + fields[11], os.SEEK_CUR)  # the name and the extra field
    left = info.compress_size
    inflate = zlib.decompressobj(-15) if info.compress_type == zipfile.ZIP_DEFLATED else None
    consumed = written = 0  # compressed bytes inflated so far (not merely read ahead), bytes inflated
    crc = 0

    def check(n):
        nonlocal written
        written += n
        budget[0] -= n
        if budget[0] < 0:
            raise InputError(archive, entry, f"entry refused: the archive unpacks to more than "
                                             f"{limits.total_bytes:,} bytes")
        if written > info.file_size:
            raise InputError(archive, entry, f"entry refused: it inflates past its declared {info.file_size:,} bytes")
        if written > limits.ratio * consumed + limits.ratio_slack_bytes:
            raise InputError(archive, entry, f"entry refused: it inflates more than {limits.ratio:g} times (a zip "
                                             "bomb?)")

    while left > 0:
        raw = fp.read(min(_CHUNK, left))
        if not raw:
            raise InputError(archive, entry, "entry refused: the archive ends inside it (a truncated zip)")
        left -= len(raw)
        if inflate is None:
            consumed += len(raw)
            check(len(raw))
            crc = zlib.crc32(raw, crc)
            yield raw
            continue
        data = raw
        while data:
            try:
                out = inflate.decompress(data, _CHUNK)
            except zlib.error as exc:
                raise InputError(archive, entry, f"entry refused: bad deflate data ({exc})") from None
            consumed += len(data) - len(inflate.unconsumed_tail)
            data = inflate.unconsumed_tail
            if out:
                check(len(out))
                crc = zlib.crc32(out, crc)
                yield out
    if inflate is not None:
        out = inflate.flush()
        if out:
            check(len(out))
            crc = zlib.crc32(out, crc)
            yield out
    if written != info.file_size or crc != info.CRC:
        raise InputError(archive, entry, "entry refused: its size or CRC does not match the archive's (a damaged "
                                         "zip)")


def _open_zip(archive: Path):
    try:
        return zipfile.ZipFile(archive)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, NotImplementedError, ValueError) as exc:
        raise InputError(archive, None, f"not a readable zip file ({exc})") from None
    except OSError as exc:
        raise InputError(archive, None, f"cannot read the archive ({exc.strerror or exc})") from None


def entry_names(archive, limits: Limits) -> list[str]:
    """The normalised paths of the files in ``archive``, the names, kinds and count checked as :func:`unpack`
    checks them (the sizes are checked only while inflating: :func:`scan`, :func:`unpack`)."""
    archive = check_archive_file(archive, limits)
    with _open_zip(archive) as z:
        return [rel for _, rel, is_dir in _plan(archive, z, limits) if not is_dir]


def scan(archive, limits: Limits) -> list[str]:
    """Every check of :func:`unpack`, nothing written: the normalised paths of the files, or InputError."""
    archive = check_archive_file(archive, limits)
    budget = [limits.total_bytes]
    with _open_zip(archive) as z:
        plan = _plan(archive, z, limits)
        try:
            for info, _, is_dir in plan:
                if not is_dir:
                    for _ in _stream(archive, z, info, limits, budget):
                        pass
        except OSError as exc:
            raise InputError(archive, None, f"cannot read the archive ({exc.strerror or exc})") from None
    return [rel for _, rel, is_dir in plan if not is_dir]


def unpack(archive, target, limits: Limits) -> Path:
    """Unpack the zip ``archive`` into the folder ``target`` (which must not exist; its parent must), checked
    as the module docstring says; returns ``target``.  Everything is written into a fresh temporary folder
    beside ``target`` and renamed to it when complete: a refusal (InputError naming the archive and the
    entry) or any other failure leaves nothing behind.  Where ``target`` appears meanwhile (another process
    unpacked the same archive), FileExistsError."""
    archive = check_archive_file(archive, limits)
    target = Path(target)
    budget = [limits.total_bytes]
    with _open_zip(archive) as z:
        plan = _plan(archive, z, limits)
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.unpack-", dir=target.parent))
        except OSError as exc:
            raise InputError(archive, None, f"cannot unpack into {target.parent} ({exc.strerror or exc})") from None
        try:
            for info, rel, is_dir in plan:
                dest = tmp.joinpath(*rel.split("/"))
                if is_dir:
                    dest.mkdir(mode=0o755, parents=True, exist_ok=True)
                    continue
                dest.parent.mkdir(mode=0o755, parents=True, exist_ok=True)
                mode = 0o755 if (info.external_attr >> 16) & stat.S_IXUSR else 0o644
                with os.fdopen(os.open(dest, _CREATE, mode), "wb") as f:
                    for chunk in _stream(archive, z, info, limits, budget):
                        f.write(chunk)
        except BaseException as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            if isinstance(exc, OSError):
                raise InputError(archive, None, f"cannot unpack into {target.parent} "
                                                f"({exc.strerror or exc})") from None
            raise
    try:
        os.rename(tmp, target)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if target.exists():
            raise FileExistsError(errno.EEXIST, "unpacked meanwhile", str(target)) from None
        raise InputError(archive, None, f"cannot unpack into {target} ({exc.strerror or exc})") from None
    return target


def read_entry(archive, name: str, limit: int, limits: Limits) -> bytes:
    """The bytes of the entry ``name`` of ``archive``, read with the caps of :func:`unpack` and at most ``limit``
    bytes (more: InputError naming the entry)."""
    archive = check_archive_file(archive, limits)
    with _open_zip(archive) as z:
        plan = _plan(archive, z, limits)
        hits = [info for info, rel, is_dir in plan if rel == name and not is_dir]
        if not hits:
            raise InputError(archive, name, "the archive has no such entry")
        info = hits[0]
        if info.file_size > limit:
            raise InputError(archive, name, f"is {info.file_size:,} bytes, more than {limit:,}")
        budget = [min(limits.total_bytes, limit)]
        try:
            return b"".join(_stream(archive, z, info, limits, budget))
        except OSError as exc:
            raise InputError(archive, name, f"cannot read ({exc.strerror or exc})") from None


def read_file(path, source, field, limit: int = MAX_XML_BYTES) -> bytes:
    """The bytes of the unpacked file ``path`` (a regular file, at most ``limit`` bytes; no link followed), or
    InputError naming ``source`` and ``field``."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise InputError(source, field, "is missing") from None
    except OSError as exc:
        raise InputError(source, field, f"cannot read ({exc.strerror or exc})") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise InputError(source, field, "is not a regular file")
        data = f.read(limit + 1)
    if len(data) > limit:
        raise InputError(source, field, f"is more than {limit:,} bytes")
    return data


def parse_xml(data: bytes, source, field) -> ET.Element:
    """The root element of the XML ``data`` (from ``source``, the entry ``field``): a document type declaration
    is refused (so no entity is declared: no external entities, no entity expansion), as is a document larger
    than :data:`MAX_XML_BYTES`; anything else that is not valid XML is an InputError naming both."""
    if len(data) > MAX_XML_BYTES:
        raise InputError(source, field, f"is {len(data):,} bytes, more than the {MAX_XML_BYTES:,} an XML file may have")
    # a first pass by expat that stops at a document type declaration, before anything in it is expanded
    check = expat.ParserCreate()

    def refuse(*_):
        raise _Refused

    check.StartDoctypeDeclHandler = refuse
    check.EntityDeclHandler = refuse
    try:
        check.Parse(data, True)
        return ET.fromstring(data)
    except _Refused:
        raise InputError(source, field, "has a document type declaration (DOCTYPE: refused, no entities are "
                                        "expanded)") from None
    except (expat.ExpatError, ET.ParseError) as exc:
        raise InputError(source, field, f"is not valid XML (not well-formed: {exc})") from None


class _Refused(Exception):
    pass

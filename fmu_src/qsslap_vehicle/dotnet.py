"""Reading OptimumLap's .NET BinaryWriter streams (``.OLVeh``, ``.OLTra``).

A string is a 7-bit-encoded (LEB128) byte length followed by UTF-8 bytes; numbers are
little-endian float64, array counts int32, section record counts uint16.  Every file ends with
the 20-byte SHA-1 of all bytes before it.
"""

from __future__ import annotations

import hashlib
import math
import struct

from .errors import InputError, input_path, regular_file_size

#: Largest OptimumLap file read [bytes]: OptimumLap's own files are under 100 kB (a track of
#: 1000 segments with its per-node elevation); 64 MiB is any plausible track many times over.
MAX_BINARY_FILE_BYTES = 64 * 2**20


class BinaryStream:
    """A cursor over the bytes of one file, raising :class:`InputError` naming the field."""

    def __init__(self, data: bytes, source):
        self.data = data
        self.source = source
        self.pos = 0

    def _need(self, n, field):
        if self.pos + n > len(self.data):
            raise InputError(self.source, field, f"file ends early (truncated at byte {self.pos})")

    def byte(self, field):
        self._need(1, field)
        self.pos += 1
        return self.data[self.pos - 1]

    def string(self, field):
        n = shift = 0
        while True:
            c = self.byte(field)
            n |= (c & 0x7F) << shift
            shift += 7
            if c < 0x80:
                break
            if shift > 28:
                raise InputError(self.source, field, "bad string length prefix")
        self._need(n, field)
        raw = self.data[self.pos:self.pos + n]
        self.pos += n
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            raise InputError(self.source, field, "string is not UTF-8 text") from None

    def uint16(self, field):
        self._need(2, field)
        (v,) = struct.unpack_from("<H", self.data, self.pos)
        self.pos += 2
        return v

    def float64(self, field):
        self._need(8, field)
        (v,) = struct.unpack_from("<d", self.data, self.pos)
        self.pos += 8
        if not math.isfinite(v):
            raise InputError(self.source, field, f"value is {v}, not a finite number")
        return v

    def float64_array(self, field):
        self._need(4, field)
        (n,) = struct.unpack_from("<i", self.data, self.pos)
        self.pos += 4
        if n < 0 or n > 10_000_000:
            raise InputError(self.source, field, f"bad array length {n}")
        return [self.float64(f"{field}[{i + 1}]") for i in range(n)]


def read_checked(path, argument="path") -> BinaryStream:
    """Open an OptimumLap file and check its SHA-1 trailer; return a stream over the body.

    Anything but a regular file of at most :data:`MAX_BINARY_FILE_BYTES` (a FIFO, a device, a
    directory) is refused before it is opened; a ``path`` that is not a path raises
    :class:`~.errors.ArgumentTypeError` naming ``argument``.
    """
    path = input_path(path, argument)
    regular_file_size(path, MAX_BINARY_FILE_BYTES)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, None, f"cannot read file ({exc.strerror})") from None
    if len(data) < 21:
        raise InputError(path, "SHA-1 trailer", "file too short to be an OptimumLap file (truncated?)")
    body, trailer = data[:-20], data[-20:]
    if hashlib.sha1(body).digest() != trailer:
        raise InputError(path, "SHA-1 trailer",
                         "checksum does not match the contents (file truncated or altered)")
    return BinaryStream(body, path)


def read_records(stream: BinaryStream, array_keys) -> dict:
    """One section: uint16 count, then records ``key, key, display, unit kind, editable, type, value``."""
    out = {}
    n = stream.uint16("record count")
    for _ in range(n):
        key = stream.string("record key")
        for what in ("key", "display name", "unit kind", "editable flag"):
            stream.string(f"{key} ({what})")
        code = stream.string(f"{key} (type code)")
        if code not in ("4", "5", "6"):
            raise InputError(stream.source, key, f"unknown type code {code!r} (expected 4, 5 or 6)")
        is_array = key in array_keys or key.endswith("data") or key.endswith("gearshiftpoints")
        out[key] = stream.float64_array(key) if is_array else stream.float64(key)
    return out

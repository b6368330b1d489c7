"""The FMU file, checked before anything is extracted or instantiated, and its modelDescription.

:func:`check_fmu_file` checks the archive (its size, entries and modelDescription.xml through the one unpacker,
:mod:`qsslap.io.archive`), the FMI version, co-simulation, GUID and a binary for this platform;
:func:`model_description` reads fmpy's ModelDescription from the checked modelDescription.xml alone.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import input_error

MAX_MODEL_DESCRIPTION_BYTES = 64 * 2**20  #: a larger modelDescription.xml is refused unread
_checked: dict[tuple, tuple] = {}  # (path, mtime, size) -> (model identifier, modelDescription bytes)


def file_key(path: Path) -> tuple:
    st = os.stat(path)
    return (str(path.resolve()), st.st_mtime_ns, st.st_size)


def check_fmu_file(path) -> str:
    """Check that ``path`` is an FMI 2.0 or 3.0 co-simulation FMU with a binary for this platform, before
    anything is extracted or instantiated; its model identifier, or InputError naming the file and
    what is wrong: larger than ``qsslap.io.archive.FMU_LIMITS``, not a zip, an entry that could leave the
    folder it is unpacked into (``qsslap.io.archive``), no or a broken ``modelDescription.xml`` (a document
    type declaration is refused: no entities), another FMI version or no co-simulation, no GUID (FMI 3.0:
    instantiationToken), no binary for this platform."""
    _model_description_bytes(Path(path))
    return _checked[file_key(Path(path))][0]


def _model_description_bytes(path: Path) -> bytes:
    """The checked modelDescription.xml of ``path`` (see :func:`check_fmu_file`)."""
    from ..io import archive

    limits = archive.FMU_LIMITS
    archive.check_archive_file(path, limits)
    key = file_key(path)
    if key in _checked:
        return _checked[key][1]
    paths = archive.entry_names(path, limits)
    if "modelDescription.xml" not in paths:
        raise input_error(path, None, "not an FMU: the zip has no modelDescription.xml")
    text = archive.read_entry(path, "modelDescription.xml", MAX_MODEL_DESCRIPTION_BYTES, limits)
    root = archive.parse_xml(text, path, "modelDescription.xml")
    if root.tag != "fmiModelDescription":
        raise input_error(path, "modelDescription.xml", f"root element is <{root.tag}>, not <fmiModelDescription>")
    version = root.get("fmiVersion") or ""
    fmi3 = version.startswith("3.")
    cs = root.find("CoSimulation")
    if (version != "2.0" and not fmi3) or cs is None:
        what = f"FMI {version}" if version == "2.0" or fmi3 else f"FMI {version or '(no fmiVersion)'}"
        raise input_error(path, None, f"not an FMI 2.0 or 3.0 co-simulation FMU ({what}"
                           f"{' without co-simulation' if cs is None and (version == '2.0' or fmi3) else ''})")
    token = "instantiationToken" if fmi3 else "guid"
    if not (root.get(token) or "").strip():
        raise input_error(path, "modelDescription.xml", f"has no {token}")
    ident = cs.get("modelIdentifier")
    if not ident:
        raise input_error(path, "modelDescription.xml", "CoSimulation has no modelIdentifier")
    if "/" in ident or ident in (".", ".."):
        raise input_error(path, "modelDescription.xml", f"modelIdentifier {ident[:80]!r} is not a file name")
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    binary = f"binaries/{platform_tuple if fmi3 else platform}/{ident}{sharedLibraryExtension}"
    if binary not in paths:
        have = sorted({n.split("/")[1] for n in paths if n.startswith("binaries/") and n.count("/") >= 2})
        raise input_error(path, None, f"has no binary for this platform ({binary}; it has "
                           f"{', '.join(have) if have else 'no binaries'})")
    _checked[key] = (ident, text)
    return text


def model_description(path):
    """fmpy's ModelDescription of the FMU ``path``, read from its checked modelDescription.xml (never from a
    file it names); fmpy's own problems with it (schema validation, values) as InputError."""
    import io
    import zipfile

    from fmpy import read_model_description

    text = _model_description_bytes(Path(path))
    only = io.BytesIO()  # fmpy reads a file object as a zip: one holding the checked modelDescription alone
    with zipfile.ZipFile(only, "w", zipfile.ZIP_STORED) as z:
        z.writestr("modelDescription.xml", text)
    only.seek(0)
    try:
        return read_model_description(only)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exceptions (and ValidationError) for bad content
        problem = " ".join(str(exc).split())
        raise input_error(path, "modelDescription.xml", f"fmpy cannot read it ({problem[:300]})") from None

"""Where the bundled data is: ``tracks/`` and ``vehicles/`` of a checkout, or the same folders
installed as package data (``qsslap/_tracks``, ``qsslap/_vehicles``)."""

from __future__ import annotations

from pathlib import Path

_PACKAGE_ROOT = Path(__file__).resolve().parents[1]  #: the package qsslap (master/ in a checkout)


def bundled_dir(name: str) -> Path:
    """The bundled ``tracks`` or ``vehicles`` folder (checkout first, then installed package data).

    Returns the checkout's path when neither exists, so that a missing file is reported by name.
    """
    candidates = (_PACKAGE_ROOT.parent / name, _PACKAGE_ROOT / f"_{name}")
    for d in candidates:
        if d.is_dir():
            return d
    return candidates[0]

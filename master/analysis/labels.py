"""Display names of vehicles in legends, table headers and reports.

:func:`vehicle_labels` gives each car its name (the TOML ``name`` key, the ``.OLVeh`` header
name; a file without one: its file stem) or the label the user gave, and makes the list unique:
equal names get their file's parent folder appended (``car (a)``, ``car (b)``); names still
equal after that get a counter (``car (a) #2``).
"""

from __future__ import annotations

from pathlib import Path

from qsslap_vehicle.errors import ArgumentError


def _name_and_source(item):
    """(name, source path or None) of a Vehicle or a vehicle file path."""
    if hasattr(item, "values") and hasattr(item, "name"):
        src = getattr(item, "source", None)
        return str(item.name), (Path(src) if src and not str(src).startswith("<") else None)
    from qsslap_vehicle.vehicle import load_vehicle

    return str(load_vehicle(item).name), Path(item)


def unique(names, sources=None) -> list[str]:
    """``names`` made unique: duplicates get their source's parent folder, then a counter."""
    names = list(names)
    sources = list(sources) if sources is not None else [None] * len(names)
    out = list(names)
    dup = [i for i, n in enumerate(names) if names.count(n) > 1]
    for i in dup:
        src = sources[i]
        folder = src.resolve().parent.name if src is not None else ""
        if folder:
            out[i] = f"{names[i]} ({folder})"
    seen = {}
    for i, n in enumerate(out):
        if out.count(n) > 1:
            seen[n] = seen.get(n, 0) + 1
            if seen[n] > 1:
                out[i] = f"{n} #{seen[n]}"
    return out


def vehicle_labels(paths_or_vehicles, labels=None) -> list[str]:
    """One unique display name per vehicle (file path or Vehicle), ``labels`` taking precedence.

    ``labels``: None, or one text per vehicle (an empty text: the vehicle's own name).
    """
    items = list(paths_or_vehicles)
    if labels is not None and len(labels) not in (0, len(items)):
        raise ArgumentError("labels", f"{len(labels)} labels for {len(items)} vehicles")
    pairs = [_name_and_source(x) for x in items]
    names = [n for n, _ in pairs]
    if labels:
        names = [str(lab).strip() or n for lab, n in zip(labels, names)]
    return unique(names, [s for _, s in pairs])

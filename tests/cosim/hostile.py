"""Small hostile archives, made in the test: stand-in FMUs (a modelDescription, an empty binary), SSP archives
of them, and the entries an attacker plants (``..`` names, links, devices, zip bombs).

The stand-in FMUs pass every check made before an FMU runs (their variables are qsslap's closed loop's);
their binary is empty, so running one ends in "cannot be loaded" - nothing in them ever runs.
"""

from __future__ import annotations

import stat
import struct
import zipfile
from pathlib import Path

from fmpy import platform

from qsslap.cosim import names
from qsslap.cosim.format import CAR_FMU, CAR_SSV, DRIVER_FMU, PROFILE, SSD_NAME
from qsslap.cosim.ssp import write_ssd, write_ssv

GUID = "{11111111-2222-3333-4444-555555555555}"
CAR_VARS = [(names.CAR_THROTTLE, "input", "Real"), (names.CAR_BRAKE, "input", "Real"),
            (names.CAR_CURVATURE, "input", "Real"), (names.CAR_S, "output", "Real"), (names.CAR_V, "output", "Real"),
            (names.CAR_GRIP_USED, "output", "Real"), (names.CAR_V_START, "parameter", "Real"),
            (names.CAR_TIME_DOMAIN, "parameter", "Boolean"), ("mass_kg", "parameter", "Real")]
DRIVER_VARS = [(names.DRV_S, "input", "Real"), (names.DRV_V, "input", "Real"),
               (names.DRV_THROTTLE, "output", "Real"), (names.DRV_BRAKE, "output", "Real"),
               (names.DRV_CURVATURE, "output", "Real"), (names.DRV_GRADE, "output", "Real"),
               (names.DRV_TARGET, "output", "Real")]
CAR_VALUES = {names.CAR_TIME_DOMAIN: True, names.CAR_V_START: 0.0, names.CAR_THROTTLE: 1.0, names.CAR_BRAKE: 0.0,
              names.CAR_CURVATURE: 0.0}


def model_description(variables, *, ident="Fake", guid=GUID, extra="") -> bytes:
    """An FMI 2.0 co-simulation modelDescription with ``variables`` ((name, causality, type))."""
    rows, outputs = [], []
    for i, (name, causality, kind) in enumerate(variables, 1):
        start = ' start="0"' if kind == "Real" else ' start="false"' if kind == "Boolean" else ' start="0"'
        start = start if causality in ("input", "parameter") else ""
        variability = (' variability="fixed"' if causality == "parameter" else
                       ' variability="discrete"' if kind != "Real" else "")
        rows.append(f'<ScalarVariable name="{name}" valueReference="{i}" causality="{causality}"{variability}>'
                    f"<{kind}{start}/></ScalarVariable>")
        if causality == "output":
            outputs.append(f'<Unknown index="{i}"/>')
    structure = f"<Outputs>{''.join(outputs)}</Outputs>" if outputs else ""
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n{extra}<fmiModelDescription fmiVersion="2.0" modelName="{ident}" '
            f'guid="{guid}" numberOfEventIndicators="0"><CoSimulation modelIdentifier="{ident}"/>'
            f"<ModelVariables>{''.join(rows)}</ModelVariables><ModelStructure>{structure}</ModelStructure>"
            "</fmiModelDescription>").encode()


def write_zip(path: Path, entries) -> Path:
    """A zip of ``entries``: (name or ZipInfo, bytes) pairs, deflated."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries:
            if isinstance(name, zipfile.ZipInfo):
                z.writestr(name, data)
            else:
                z.writestr(name, data, compress_type=zipfile.ZIP_DEFLATED)
    return Path(path)


def fmu_entries(variables, *, ident="Fake", md=None, extra=()) -> list:
    return [("modelDescription.xml", md if md is not None else model_description(variables, ident=ident)),
            (f"binaries/{platform}/{ident}.so", b""), *extra]


def fake_fmu(path: Path, variables, **kw) -> Path:
    return write_zip(path, fmu_entries(variables, **kw))


def link_entry(name: str, target: str = "/etc/passwd"):
    """A zip entry whose external attributes mark a symbolic link to ``target``."""
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info, target.encode()


def device_entry(name: str):
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = (stat.S_IFCHR | 0o666) << 16
    return info, b""


def bomb_entry(name: str = "bomb.bin", mib: int = 8):
    """``mib`` MiB of zeros, deflated (a few kB in the archive)."""
    info = zipfile.ZipInfo(name)
    info.compress_type = zipfile.ZIP_DEFLATED
    return info, bytes(mib * 2**20)


def lie_about_size(path: Path, name: str, declared: int) -> None:
    """Rewrite the uncompressed size the zip declares for ``name`` (central directory and local header) to
    ``declared``: the entry then inflates to more than it says."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(name)
    struct.pack_into("<L", data, info.header_offset + 22, declared)  # local header: uncompressed size
    pos = data.find(b"PK\x01\x02")
    while pos >= 0:
        n = struct.unpack_from("<H", data, pos + 28)[0]
        if bytes(data[pos + 46:pos + 46 + n]).decode() == name:
            struct.pack_into("<L", data, pos + 24, declared)  # central directory: uncompressed size
            break
        pos = data.find(b"PK\x01\x02", pos + 4)
    path.write_bytes(bytes(data))


PROFILE_TEXT = ("# qsslap QSS profile: test, lap 4.5 s\n# length_m: 75.0\n# closed: false\n"
                "s_m,v_mps,curvature_1pm,grade_rad,throttle,brake\n0.0,0.0,0.0,0.0,1.0,0.0\n75.0,30.0,0.0,0.0,1.0,0.0\n")


def ssp_entries(tmp: Path, *, stop_s=7.0, step_s=0.01, ssd_edit=None, car_values=None, car=None, driver=None,
                extra=(), ssv_text=None) -> list:
    """The entries of an SSP archive of stand-in FMUs (``ssd_edit(text) -> text`` changes the SSD)."""
    tmp.mkdir(parents=True, exist_ok=True)
    values = dict(CAR_VALUES if car_values is None else car_values)
    write_ssv(tmp / "car.ssv", values, "vehicle")
    car_params = [(k, "parameter", "Boolean" if isinstance(v, bool) else "Real") for k, v in values.items()
                  if k not in (names.CAR_THROTTLE, names.CAR_BRAKE, names.CAR_CURVATURE)]
    write_ssd(tmp / "ssd.xml", stop_s=stop_s, step_s=step_s, connections=names.CONNECTIONS, car_params=car_params,
              has_grade=False)
    ssd = (tmp / "ssd.xml").read_text(encoding="utf-8")
    if ssd_edit is not None:
        ssd = ssd_edit(ssd)
    car_fmu = write_zip(tmp / "car.fmu", car if car is not None else fmu_entries(CAR_VARS, ident="Car"))
    driver_fmu = write_zip(tmp / "driver.fmu", driver if driver is not None else fmu_entries(DRIVER_VARS,
                                                                                             ident="Driver"))
    ssv = (tmp / "car.ssv").read_bytes() if ssv_text is None else ssv_text.encode()
    return [(SSD_NAME, ssd.encode()), (CAR_FMU, car_fmu.read_bytes()), (DRIVER_FMU, driver_fmu.read_bytes()),
            (CAR_SSV, ssv), (PROFILE, PROFILE_TEXT.encode()), *extra]


def fake_ssp(path: Path, **kw) -> Path:
    return write_zip(path, ssp_entries(path.parent / f".{path.stem}-parts", **kw))

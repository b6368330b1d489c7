"""OptimumLap ``.OLVeh`` files kept whole: every header string and every record, in file order.

:func:`qsslap_vehicle.vehicle.read_olveh` reads what qsslap models; this module keeps the rest
(header strings, each record's display name, unit kind, editable flag and type code, and the
records qsslap does not model, such as OptimumLap's vehicle KPIs), so that an ``.OLVeh`` can be
written again byte for byte (:func:`encode`), with the SHA-1 trailer OptimumLap checks.

Layout (MODEL.md, "File formats"): a 0 byte, 13 header strings, then two sections, each a
uint16 record count followed by records ``key, key, display name, unit kind, editable, type
code, value``; value is one float64, or (keys ending in ``data`` / ``gearshiftpoints``) an int32
count and that many float64.  Strings are 7-bit-length-prefixed UTF-8; the file ends with the
20-byte SHA-1 of everything before it.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass, field

from qsslap_vehicle.dotnet import read_checked
from qsslap_vehicle.errors import InputError
from qsslap_vehicle.vehicle import OLVEH_HEADER_STRINGS


def is_array_key(key: str) -> bool:
    """Whether a record holds an array (the reader's rule)."""
    return key.endswith("data") or key.endswith("gearshiftpoints")


@dataclass
class Record:
    """One record: ``key`` (written twice; ``key2`` where the two differ), its labels and its value."""

    key: str
    display: str
    unit_kind: str
    editable: str  #: "True" / "False"
    code: str  #: "4" (input), "5" (computed output), "6"
    value: float | list
    key2: str | None = None

    def layout(self) -> list[str]:
        """The record's strings as a list (``key2`` appended only where it differs)."""
        out = [self.key, self.display, self.unit_kind, self.editable, self.code]
        return out + ([self.key2] if self.key2 not in (None, self.key) else [])


@dataclass
class OLVehFile:
    """A whole ``.OLVeh``: header strings and the two sections of records."""

    header: list[str]
    sections: list[list[Record]] = field(default_factory=lambda: [[], []])

    def records(self):
        return [r for sec in self.sections for r in sec]


def parse(path) -> OLVehFile:
    """Read an ``.OLVeh`` whole (SHA-1 checked); :class:`InputError` naming the field on bad data."""
    s = read_checked(path)
    if s.byte("header") != 0:
        raise InputError(path, "header", "not an OptimumLap vehicle file (first byte is not 0)")
    header = [s.string(f"header string {i + 1}") for i in range(OLVEH_HEADER_STRINGS)]
    sections = []
    for _ in range(2):
        recs = []
        for _ in range(s.uint16("record count")):
            key = s.string("record key")
            key2 = s.string(f"{key} (key)")
            display = s.string(f"{key} (display name)")
            unit = s.string(f"{key} (unit kind)")
            editable = s.string(f"{key} (editable flag)")
            code = s.string(f"{key} (type code)")
            value = s.float64_array(key) if is_array_key(key) else s.float64(key)
            recs.append(Record(key, display, unit, editable, code, value, None if key2 == key else key2))
        sections.append(recs)
    if s.pos != len(s.data):
        raise InputError(path, "records", f"{len(s.data) - s.pos} unexpected bytes after the last record")
    return OLVehFile(header, sections)


def _string(text: str) -> bytes:
    raw = text.encode("utf-8")
    n, out = len(raw), bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        out.append(b | (0x80 if n else 0))
        if not n:
            break
    return bytes(out) + raw


def encode(olveh: OLVehFile) -> bytes:
    """The bytes of an ``.OLVeh``: body, then the SHA-1 of the body."""
    if len(olveh.header) != OLVEH_HEADER_STRINGS:
        raise InputError("<OLVeh>", "header", f"needs {OLVEH_HEADER_STRINGS} strings, got {len(olveh.header)}")
    body = bytearray(b"\x00")
    for text in olveh.header:
        body += _string(text)
    for sec in olveh.sections:
        body += struct.pack("<H", len(sec))
        for r in sec:
            for text in (r.key, r.key2 or r.key, r.display, r.unit_kind, r.editable, r.code):
                body += _string(text)
            if is_array_key(r.key):
                vals = list(r.value) if isinstance(r.value, (list, tuple)) else [r.value]
                body += struct.pack("<i", len(vals)) + struct.pack(f"<{len(vals)}d", *map(float, vals))
            else:
                body += struct.pack("<d", float(r.value))
    return bytes(body) + hashlib.sha1(bytes(body)).digest()


#: OptimumLap 1.0.5's records as its sample files order them, for a file written from scratch:
#: (key, display name, unit kind, editable, type code); ``{i}``/``{j}`` = gear i to j
INPUT_LAYOUT = (
    ("mass", "Vehicle Mass", "Mass", "True", "4"),
    ("dragcoefficient", "Drag Coefficient", "Unitless", "True", "4"),
    ("liftcoefficient", "Downforce Coefficient", "Unitless", "True", "4"),
    ("frontarea", "Frontal Area", "Area", "True", "4"),
    ("driveefficiency", "Drivetrain Efficiency", "Ratio", "True", "4"),
    ("tireradius", "Tire Rolling Radius", "Length", "True", "4"),
    ("airdensity", "Air Density", "Density", "True", "4"),
    ("weightdrivenwheel", "Percent Weight on Driven Wheel", "Ratio", "False", "4"),
    ("finaldriveratio", "Final Drive Ratio", "Unitless", "True", "4"),
    ("longfriction", "Longitudinal Friction", "Unitless", "True", "4"),
    ("latfriction", "Lateral Friction", "Unitless", "True", "4"),
    ("fuelenergydensity", "Fuel Energy Density", "EnergyDensity", "True", "4"),
    ("engineefficiency", "Engine Thermal Efficiency", "Ratio", "True", "4"),
    ("tirerollingdrag", "Tire Rolling Drag", "Unitless", "True", "4"),
    ("powerfactor", "Power Scaling Factor", "Ratio", "True", "4"),
    ("aerofactor", "Aero Scaling Factor", "Ratio", "True", "4"),
    ("gripfactor", "Grip Scaling Factor", "Ratio", "True", "4"),
)
SHIFT_LAYOUT = (
    ("shiftPoint{i}to{j}", "Shift Point [{i} to {j}]", "SpeedAngular", "False", "5"),
    ("shiftSpeed{i}to{j}", "Shift Speed [{i} to {j}]", "SpeedLinear", "False", "5"),
)
OUTPUT_LAYOUT = (
    ("topSpeed", "Top Speed", "SpeedLinear", "False", "5"),
    ("accelerationtimetospeed", "Acceleration Time To Speed [27.778 km/h]", "Time", "False", "5"),
    ("accelerationtimefordistance", "Acceleration Time For Distance [100 m]", "Time", "False", "5"),
    ("decelerationtimeforspeed", "Deceleration Time For Speed [27.778 km/h]", "Time", "False", "5"),
    ("decelerationdistanceforspeed", "Deceleration Distance For Speed [27.778 km/h]", "Length", "False", "5"),
    ("masslatfriction", "Mass Lateral Friction", "Mass", "True", "4"),
    ("sensitivitylatfriction", "Load Sensitivity Lateral Friction", "Unitless", "True", "4"),
    ("masslongfriction", "Mass Longitudinal Friction", "Mass", "True", "4"),
    ("sensitivitylongfriction", "Load Sensitivity Longitudinal Friction", "Unitless", "True", "4"),
    ("aeroefficiency", "Aero Efficiency", "Unitless", "True", "4"),
    ("revlimit", "Rev Limit", "SpeedAngular", "True", "4"),
)
ARRAY_LAYOUT = (
    ("torquedata", "Torque Data", "Torque", "True", "4"),
    ("rpmdata", "RPM Data", "SpeedAngular", "True", "4"),
    ("gearratiodata", "Gear Ratio Data", "Unitless", "True", "4"),
    ("gearshiftpoints", "Gear Shift Points", "SpeedAngular", "True", "4"),
)


def default_layout(n_gears: int) -> list[list[tuple]]:
    """The two sections' record labels of a fresh file for a car with ``n_gears`` gears."""
    first = list(INPUT_LAYOUT)
    for tmpl in SHIFT_LAYOUT:
        first += [tuple(x.format(i=i, j=i + 1) for x in tmpl) for i in range(1, n_gears)]
    return [first + list(OUTPUT_LAYOUT), list(ARRAY_LAYOUT)]

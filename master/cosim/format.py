"""The SSP 1.0 archive of the closed loop, as the export writes it (:mod:`.ssp`) and a run reads it (:mod:`.run`):
the XML namespaces, the component type, the entries of the archive and the most steps its experiment may take."""

from __future__ import annotations

from xml.etree import ElementTree as ET

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
FMU_TYPE = "application/x-fmu-sharedlibrary"
SSD_NAME = "SystemStructure.ssd"
CAR_FMU, DRIVER_FMU, CAR_SSV, PROFILE = ("resources/car.fmu", "resources/driver.fmu", "resources/car.ssv",
                                        "resources/profile.csv")
for _p, _ns in (("ssd", SSD_NS), ("ssc", SSC_NS), ("ssv", SSV_NS), ("osp", OSP_NS)):
    ET.register_namespace(_p, _ns)

#: the most communication steps a run may take (stopTime / step): a 22 km endurance (about 25 min) at the
#: default 0.01 s step is 150,000; the logged channels of 10^6 steps take 64 MB
MAX_STEPS = 1_000_000

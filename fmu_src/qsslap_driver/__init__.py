"""qsslap's driver: a speed-profile tracking controller for the vehicle FMU's time-domain mode.

Pure functions (plain Python, standard library only, so the copy bundled in the driver FMU
needs nothing from its host): :mod:`.profile` reads and looks up the target profile by
distance, :mod:`.controller` turns it into throttle, brake and curvature.
"""

from .controller import DEFAULTS, ControllerState, command, drive, preview_distance_m
from .profile import Profile, load_profile, profile_text, read_profile_text

__all__ = ["DEFAULTS", "ControllerState", "Profile", "command", "drive", "load_profile", "preview_distance_m",
           "profile_text", "read_profile_text"]

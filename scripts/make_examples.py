"""Regenerate the small sample data in examples/ that README's first study uses.

    python scripts/make_examples.py

SYNTHETIC DATA, made by qsslap itself from the bundled endurance lap (tracks/endurance.csv), with a fixed
seed so the files are the same on every run:

* ``endurance_xy.csv``: the lap's centre line, x/y every ~2 m with 2 cm of noise (``track import --kind xy``);
* ``endurance_gps.gpx``: the same line as a GPS trace (1 Hz-like spacing of ~5 m, 0.3 m of noise), placed at an
  arbitrary site (the projection is the importer's own: WGS-84 local tangent plane) (``--kind gps``);
* ``endurance_cones.yaml``: a cone map, cones 1.5 m either side of the line every ~5 m (``--kind cones``);
* ``endurance_log.csv``: a 20 Hz "logged" lap ``t_s,v_mps,ay_mps2`` of the RS8 with its grip scaled by 0.93 and
  its power by 0.95 (a car that is not the model's), speed noise 0.05 m/s, lateral-acceleration noise 0.2 m/s^2:
  ``track import --kind log`` and ``qsslap correlate`` (which should find grip ~0.93 and power ~0.95).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "examples"
SITE_LAT_DEG, SITE_LON_DEG = 45.0, 9.0  #: an arbitrary site (illustrative, not a real circuit)
HEADER = "# SYNTHETIC sample data made by scripts/make_examples.py from tracks/endurance.csv ({what})\n"


def _line(ds=0.5):
    import qsslap
    from qsslap.present.track_plots import track_line

    track = qsslap.load_track(ROOT / "tracks" / "endurance.csv")
    s, _, x, y = track_line(track, ds)
    return track, s, x, y


def _every(s, step):
    """Indices of the stations ~``step`` m apart, the closing station left out (a lap's last point is its first)."""
    return np.searchsorted(s, np.arange(0.0, s[-1] - 0.5 * step, step))


def _xy(s, x, y, rng):
    i = _every(s, 2.0)
    xs, ys = x[i] + rng.normal(0, 0.02, len(i)), y[i] + rng.normal(0, 0.02, len(i))
    rows = "".join(f"{a:.3f},{b:.3f}\n" for a, b in zip(xs, ys))
    return HEADER.format(what="centre line, 2 cm noise") + "x_m,y_m\n" + rows


def _gpx(s, x, y, rng):
    from qsslap.io.importers.gps import geodetic_to_enu

    i = _every(s, 5.0)
    east, north = x[i] + rng.normal(0, 0.3, len(i)), y[i] + rng.normal(0, 0.3, len(i))
    # invert the importer's projection about the site by Newton steps on (lat, lon)
    lat = np.full(len(i), SITE_LAT_DEG)
    lon = np.full(len(i), SITE_LON_DEG)
    for _ in range(8):
        e, n, _u = geodetic_to_enu(lat, lon, np.zeros_like(lat), SITE_LAT_DEG, SITE_LON_DEG, 0.0)
        lat = lat + (north - n) / 111_132.0
        lon = lon + (east - e) / (111_320.0 * np.cos(np.radians(SITE_LAT_DEG)))
    pts = "".join(f'<trkpt lat="{a:.8f}" lon="{b:.8f}"><ele>200.0</ele></trkpt>\n' for a, b in zip(lat, lon))
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            "<!-- SYNTHETIC sample data made by scripts/make_examples.py from tracks/endurance.csv: the lap as a GPS "
            "trace at an arbitrary site, 0.3 m noise -->\n"
            '<gpx version="1.1" creator="qsslap scripts/make_examples.py" xmlns="http://www.topografix.com/GPX/1/1">\n'
            "<trk><name>endurance (synthetic)</name><trkseg>\n" + pts + "</trkseg></trk></gpx>\n")


def _cones(s, x, y):
    i = _every(s, 5.0)
    dx, dy = np.gradient(x), np.gradient(y)
    norm = np.hypot(dx, dy)
    nx, ny = -dy / norm, dx / norm  # unit normal to the left
    left = [(x[j] + 1.5 * nx[j], y[j] + 1.5 * ny[j]) for j in i]
    right = [(x[j] - 1.5 * nx[j], y[j] - 1.5 * ny[j]) for j in i]
    out = [HEADER.format(what="cones 1.5 m either side of the centre line")]
    out.append("cones_left:\n" + "".join(f"- [{a:.3f}, {b:.3f}]\n" for a, b in left))
    out.append("cones_right:\n" + "".join(f"- [{a:.3f}, {b:.3f}]\n" for a, b in right))
    out.append(f"starting_pose_front_wing: [{x[0]:.3f}, {y[0]:.3f}, {np.arctan2(dy[0], dx[0]):.6f}]\n")
    return "".join(out)


def _log(track, rng):
    import qsslap

    car = qsslap.load_vehicle(ROOT / "vehicles" / "rs8.toml").replace(
        {"scaling.grip_factor": 0.93, "scaling.power_factor": 0.95})
    ch = qsslap.simulate(car, track).channels  # the flying lap
    t = np.arange(0.0, float(ch["t_s"].iloc[-1]), 0.05)
    v = np.interp(t, ch["t_s"], ch["v_mps"]) + rng.normal(0, 0.05, len(t))
    ay = np.interp(t, ch["t_s"], ch["ay_mps2"]) + rng.normal(0, 0.2, len(t))
    rows = "".join(f"{a:.2f},{b:.3f},{c:.3f}\n" for a, b, c in zip(t, v, ay))
    what = "a 20 Hz flying lap of the RS8 with grip x0.93 and power x0.95, v noise 0.05 m/s, ay noise 0.2 m/s^2"
    return HEADER.format(what=what) + "t_s,v_mps,ay_mps2\n" + rows


def main() -> int:
    from qsslap.io.outputs import write_text

    rng = np.random.default_rng(20240523)
    track, s, x, y = _line()
    files = {"endurance_xy.csv": _xy(s, x, y, rng), "endurance_gps.gpx": _gpx(s, x, y, rng),
             "endurance_cones.yaml": _cones(s, x, y), "endurance_log.csv": _log(track, rng)}
    for name, text in files.items():
        write_text(OUT / name, text, f"examples/{name}", replace=True)
        print(f"wrote examples/{name} ({len(text.encode()) // 1024} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""qsslap.io.importers.geometry: resampling, the curvature filter, closure, self-crossing, circle fits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qsslap.io.importers import geometry as geo
from qsslap_vehicle.errors import InputError


def circle(radius, spacing, noise=0.0, seed=0):
    n = int(round(2 * math.pi * radius / spacing))
    th = np.arange(n) * 2 * math.pi / n
    rng = np.random.default_rng(seed)
    return (radius * np.cos(th) + rng.normal(0, noise, n) if noise else radius * np.cos(th),
            radius * np.sin(th) + rng.normal(0, noise, n) if noise else radius * np.sin(th))


def stadium(s, straight=100.0, radius=30.0):
    """Point at distance s of a counter-clockwise stadium lap starting mid bottom straight."""
    half = straight / 2
    arc = math.pi * radius
    length = 2 * straight + 2 * arc
    s = np.mod(s, length)
    x = np.empty_like(s)
    y = np.empty_like(s)
    kind = np.empty(s.shape, dtype="U8")
    a = s < half                                  # bottom straight, second half
    x[a], y[a], kind[a] = s[a], 0.0, "straight"
    b = (s >= half) & (s < half + arc)            # right semicircle
    t = (s[b] - half) / radius
    x[b], y[b], kind[b] = half + radius * np.sin(t), radius * (1 - np.cos(t)), "arc"
    c = (s >= half + arc) & (s < half + arc + straight)
    x[c], y[c], kind[c] = half - (s[c] - half - arc), 2 * radius, "straight"
    d = (s >= half + arc + straight) & (s < half + 2 * arc + straight)
    t = (s[d] - half - arc - straight) / radius
    x[d], y[d], kind[d] = -half - radius * np.sin(t), radius * (1 + np.cos(t)), "arc"
    e = s >= half + 2 * arc + straight
    x[e], y[e], kind[e] = -half + (s[e] - half - 2 * arc - straight), 0.0, "straight"
    return x, y, kind, length


# --- acceptance: synthetic truths -----------------------------------------------------------

def test_noisy_circle_curvature_within_1pct_over_95pct_of_lap():
    x, y = circle(50.0, 2.0, noise=0.05, seed=1)
    out = geo.centreline(x, y, closed=True, ds=1.0, smooth_m=10.0)
    err = np.abs(out["curvature_1pm"] * 50.0 - 1.0)
    assert np.mean(err < 0.01) >= 0.95
    assert np.all(out["curvature_1pm"] > 0)               # counter-clockwise: left, positive
    assert out["length_m"] == pytest.approx(2 * math.pi * 50, rel=1e-3)


def test_straight_arc_straight_gives_the_arc_radius_at_its_middle():
    radius, straight, angle = 30.0, 60.0, math.pi / 2
    s = np.arange(0.0, 2 * straight + radius * angle + 1e-9, 1.0)
    x = np.where(s < straight, s, 0.0)
    y = np.zeros_like(s)
    arc = (s >= straight) & (s < straight + radius * angle)
    t = (s[arc] - straight) / radius
    x[arc], y[arc] = straight + radius * np.sin(t), radius * (1 - np.cos(t))
    after = s >= straight + radius * angle
    x[after], y[after] = straight + radius, radius + (s[after] - straight - radius * angle)
    out = geo.centreline(x, y, closed=False, ds=0.5, smooth_m=5.0)
    mid = straight + radius * angle / 2
    k_mid = np.interp(mid, out["s_m"], out["curvature_1pm"])
    assert k_mid * radius == pytest.approx(1.0, rel=0.01)
    # the straights stay straight away from the arc, the ends included
    far = (out["s_m"] < straight - 20) | (out["s_m"] > straight + radius * angle + 20)
    assert np.max(np.abs(out["curvature_1pm"][far])) < 1e-6
    assert out["length_m"] == pytest.approx(s[-1], rel=1e-3)


@pytest.mark.parametrize("seam_at", ["straight", "arc"])
def test_curvature_near_the_seam_stays_in_the_range_of_the_same_section(seam_at):
    rng = np.random.default_rng(7)
    _, _, _, length = stadium(np.array([0.0]))
    offset = 0.0 if seam_at == "straight" else 50.0 + math.pi * 30 / 2   # seam mid-straight or mid-arc
    s_in = np.arange(0.0, length - 1.0, 2.0) + offset
    x, y, _, _ = stadium(s_in)
    x = x + rng.normal(0, 0.02, len(x))
    y = y + rng.normal(0, 0.02, len(y))
    out = geo.centreline(x, y, closed=True, ds=0.5, smooth_m=3.0)
    s, k = out["s_m"], out["curvature_1pm"]
    L = out["length_m"]
    near = (s < 5.0) | (s > L - 5.0)
    # the same kind of section elsewhere: the opposite straight's / arc's middle 30 m
    centre_opposite = L / 2
    other = np.abs(s - centre_opposite) < 15.0
    lo, hi = k[other].min(), k[other].max()
    assert lo - 1e-9 <= k[near].min() and k[near].max() <= hi + 1e-9, (k[near].min(), k[near].max(), lo, hi)
    if seam_at == "arc":
        assert k[near] == pytest.approx(1 / 30, rel=0.05)
    else:
        assert np.max(np.abs(k[near])) < 0.002


def test_total_turning_of_a_closed_lap_is_one_turn():
    x, y, _, _ = stadium(np.arange(0.0, 388.0, 3.0))
    out = geo.centreline(x, y, closed=True, ds=1.0, smooth_m=4.0)
    s, k = out["s_m"], out["curvature_1pm"]
    assert np.trapezoid(k, s) == pytest.approx(2 * math.pi, rel=1e-6)
    assert out["curvature_1pm"][0] == out["curvature_1pm"][-1]
    assert (out["x_m"][0], out["y_m"][0]) == (out["x_m"][-1], out["y_m"][-1])


def test_clockwise_lap_has_negative_curvature():
    x, y = circle(20.0, 1.0)
    out = geo.centreline(x[::-1], y[::-1], closed=True, ds=1.0, smooth_m=2.0)
    assert out["curvature_1pm"] == pytest.approx(-1 / 20, rel=1e-3)


def test_unsmoothed_turning_and_smoothing_conserve_the_turning():
    x, y, _, _ = stadium(np.arange(0.0, 388.0, 5.0))
    s, xr, yr, h = geo.resample(x, y, 0.5, closed=True)
    assert np.allclose(geo.steps(xr, yr, closed=True), h, rtol=0.02)
    kraw = geo.turning_curvature(xr, yr, closed=True, spacing_m=h)
    assert np.sum(kraw) * h == pytest.approx(2 * math.pi)
    ks = geo.smooth_gaussian(kraw, h, 5.0, closed=True)
    assert np.sum(ks) * h == pytest.approx(2 * math.pi)


# --- pieces ---------------------------------------------------------------------------------

def test_resample_open_keeps_ends_and_spacing():
    x = np.array([0.0, 3.0, 3.0, 10.0])
    y = np.array([0.0, 0.0, 4.0, 4.0])
    s, xr, yr, h = geo.resample(x, y, 0.7, closed=False)
    assert (xr[0], yr[0], xr[-1], yr[-1]) == (0.0, 0.0, 10.0, 4.0)
    assert s[-1] == pytest.approx(14.0)
    assert h <= 0.7 and np.allclose(np.diff(s), h)


def test_smooth_gaussian_constant_ends_and_missing_samples():
    v = np.full(50, 3.0)
    w = np.ones(50)
    w[20:25] = 0.0
    for closed in (True, False):
        out = geo.smooth_gaussian(v, 1.0, 4.0, closed=closed, weights=w)
        assert np.allclose(out, 3.0)
    assert np.array_equal(geo.smooth_gaussian(v, 1.0, 0.0), v)


def test_smooth_positions_keeps_a_circle_and_a_line():
    x, y = circle(30.0, 0.5)
    xs, ys = geo.smooth_positions(x, y, 0.5, 5.0, closed=True)
    assert np.hypot(xs, ys) == pytest.approx(30.0, rel=(5 / 30) ** 4)
    t = np.linspace(0, 50, 101)
    xs, ys = geo.smooth_positions(2 * t, 3 - t, 0.5, 5.0, closed=False)
    assert np.allclose(xs, 2 * t) and np.allclose(ys, 3 - t)


def test_fit_circle_exact_and_noisy():
    th = np.linspace(0.3, 4.0, 12)                 # an arc, not a full circle
    xc, yc, r, rms = geo.fit_circle(3 + 7.5 * np.cos(th), -2 + 7.5 * np.sin(th))
    assert (xc, yc, r) == pytest.approx((3, -2, 7.5), abs=1e-9) and rms < 1e-9
    rng = np.random.default_rng(0)
    th = np.linspace(0, 2 * math.pi, 40, endpoint=False)
    noise = rng.normal(0, 0.05, (2, 40))
    xc, yc, r, rms = geo.fit_circle(10 * np.cos(th) + noise[0], 10 * np.sin(th) + noise[1])
    assert r == pytest.approx(10, abs=0.05) and 0.02 < rms < 0.1


def test_points_in_polygon_matches_matplotlib():
    from matplotlib.path import Path

    rng = np.random.default_rng(2)
    x, y, _, _ = stadium(np.arange(0.0, 388.0, 4.0))
    pts = rng.uniform([-90, -10], [90, 70], size=(500, 2))
    ours = geo.points_in_polygon(pts[:, 0], pts[:, 1], x, y)
    theirs = Path(np.column_stack([x, y])).contains_points(pts)
    assert np.array_equal(ours, theirs)


def test_self_crossing_found_in_a_figure_8_and_not_in_a_loop():
    t = np.linspace(0, 2 * math.pi, 80, endpoint=False)
    x8, y8 = 20 * np.sin(t), 10 * np.sin(2 * t)
    hit = geo.find_self_crossing(x8, y8, closed=True)
    assert hit is not None
    assert np.hypot(*hit[2]) < 1.0                 # the crossing at the origin
    x, y = circle(10.0, 1.0)
    assert geo.find_self_crossing(x, y, closed=True) is None
    assert geo.find_self_crossing(x[:40], y[:40], closed=False) is None


def test_heading_and_position_of_a_circle_closes():
    s = np.linspace(0, 2 * math.pi * 10, 400)
    theta, x, y = geo.heading_and_position(s, np.full_like(s, 0.1), closed=True)
    assert theta[-1] == pytest.approx(2 * math.pi)
    assert (x[-1], y[-1]) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert np.hypot(x - 0.0, y - 10.0) == pytest.approx(10.0, rel=1e-3)


def test_menger_curvature_of_circle_points():
    x, y = circle(12.0, 1.0)
    assert geo.menger_curvature(x, y, closed=True) == pytest.approx(1 / 12, rel=1e-9)
    k = geo.menger_curvature(x[:10], y[:10], closed=False)
    assert np.isnan(k[0]) and np.isnan(k[-1])


# --- malformed lines ------------------------------------------------------------------------

@pytest.mark.parametrize("x, y, closed, what", [
    ([0, 1, 2], [0, 0, 1], False, "too few points"),
    ([0, 1, 2, np.nan, 4], [0, 0, 1, 1, 2], False, "not a finite number"),
    ([0, 1, 1, 2, 3], [0, 0, 0, 1, 1], False, "duplicate point"),
    ([0, 1, 2, 1.5, 3, 4], [0, 0, 0, 0, 0, 0], False, "doubles back"),
    ([0, 10, 20, 30, 40], [0, 0, 0, 0, 1], True, "does not close"),
])
def test_check_polyline_rejects(x, y, closed, what):
    with pytest.raises(InputError, match=what):
        geo.centreline(np.array(x, float), np.array(y, float), closed=closed, source="line.csv")


def test_self_crossing_closed_lap_is_rejected_unless_allowed():
    t = np.linspace(0, 2 * math.pi, 120, endpoint=False)
    x8, y8 = 40 * np.sin(t), 20 * np.sin(2 * t)
    with pytest.raises(InputError, match="crosses itself") as exc:
        geo.centreline(x8, y8, closed=True, source="eight.csv")
    assert str(exc.value).startswith("eight.csv: segments ")
    assert "\n" not in str(exc.value)
    out = geo.centreline(x8, y8, closed=True, allow_crossing=True, smooth_m=2.0)
    assert abs(np.trapezoid(out["curvature_1pm"], out["s_m"])) < 1e-6   # a figure 8 turns 0 in all


def test_repeated_first_point_and_overshooting_tail_are_tidied():
    x, y = circle(20.0, 1.0)
    ref = geo.centreline(x, y, closed=True, smooth_m=2.0)
    again = geo.centreline(np.append(x, x[0]), np.append(y, y[0]), closed=True, smooth_m=2.0)
    assert again["length_m"] == pytest.approx(ref["length_m"], rel=1e-9)
    over = geo.centreline(np.append(x, x[:4]), np.append(y, y[:4]), closed=True, smooth_m=2.0)
    assert over["length_m"] == pytest.approx(ref["length_m"], rel=1e-3)


def test_bad_widths_are_rejected():
    x, y = circle(20.0, 1.0)
    with pytest.raises(InputError, match="smoothing width"):
        geo.centreline(x, y, closed=True, smooth_m=-1.0)
    with pytest.raises(InputError, match="station spacing"):
        geo.centreline(x, y, closed=True, ds=0.0)


def test_long_kernels_are_convolved_by_fft_to_round_off(monkeypatch):
    rng = np.random.default_rng(3)
    v, k = rng.normal(size=3000), geo.gaussian_kernel(0.1, 40.0, order=2)    # 3201 taps
    direct = np.convolve(v, k, mode="full")
    monkeypatch.setattr(geo, "_DIRECT_MAX_OPS", 0)                          # force the FFT path
    fft = geo._linear_convolve(v, k)
    assert fft.shape == direct.shape
    np.testing.assert_allclose(fft, direct, rtol=0, atol=1e-12 * np.abs(direct).max())
    x, y = circle(50.0, 0.5)
    a = geo.smooth_positions(x, y, 0.5, 20.0, closed=False)
    monkeypatch.setattr(geo, "_DIRECT_MAX_OPS", 10**12)                      # force the direct sum
    b = geo.smooth_positions(x, y, 0.5, 20.0, closed=False)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_line_limits_name_the_argument():
    from qsslap_vehicle.errors import ArgumentError

    x, y = circle(20.0, 1.0)                                                  # a 126 m lap
    with pytest.raises(ArgumentError, match="line's length") as exc:
        geo.centreline(x, y, closed=True, smooth_m=70.0, source="line.csv")
    assert exc.value.argument == "smooth_m" and str(exc.value).startswith("line.csv: smooth_m: ")
    with pytest.raises(ArgumentError, match="below the smallest") as exc:
        geo.centreline(x, y, closed=True, ds=1e-6, source="line.csv")
    assert exc.value.argument == "ds"

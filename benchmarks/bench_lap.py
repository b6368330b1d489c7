"""Benchmark: one converged closed lap of FSAE Michigan Endurance 2014 (ds = 0.25 m).

Prints the CPU time (``time.process_time``, min and median of repeated runs) of

* ``qsslap.simulate(car, track, ds=0.25).lap_time`` - the three passes (channels and KPIs are
  lazy: not built);
* ``qsslap.simulate(...).kpis`` - the lap and its KPIs (compiled per-node arrays and KPI kernel);
* ``qsslap.simulate(...).channels`` - the lap and its channels (the pandas DataFrame);

each from a fresh copy of the Track (``dataclasses.replace``), so the mesh is built inside
every timed call; beside the plain-Python per-node loops of the same algorithm (the very same
pass and KPI functions and physics, not compiled: ``qsslap.solver.passes``,
``qsslap.solver.kpis``), measured in the same run, with the mesh also built inside, and their
ratio.  Targets: lap_time <= 1.5 ms, kpis <= 2 ms, with the mesh built inside; building the mesh of a fresh
track <= 0.3 ms, and a lap with its mesh built <= 1.5 x the passes alone (a lap call in a fresh process:
the track copies are made before the timing, so their own checks are not counted).
Then the same calls on one Track, which keeps its mesh (``Track.mesh``): a loop over setups on
one track meshes it once.

    python benchmarks/bench_lap.py [--vehicle vehicles/rs8.toml] [--track PATH] [--repeat 200]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TRACK = ROOT.parent / "shared" / "reference" / "optimumlap" / "raw" / "FSAE Michigan Endurance 2014.OLTra"


def cpu(funcs, repeat):
    """CPU times [s] (min, median) of each of ``funcs``, measured in turn (round robin), so that
    a change of load on the machine affects all alike."""
    times = [[] for _ in funcs]
    for _ in range(repeat):
        for f, ts in zip(funcs, times):
            t0 = time.process_time()
            f()
            ts.append(time.process_time() - t0)
    return [(min(ts), statistics.median(ts)) for ts in times]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default=str(ROOT / "vehicles" / "rs8.toml"))
    ap.add_argument("--track", default=str(TRACK))
    ap.add_argument("--ds", type=float, default=0.25)
    ap.add_argument("--repeat", type=int, default=200)
    args = ap.parse_args(argv)
    if not Path(args.track).exists():
        print(f"skipped: {args.track} is absent (../shared holds the reference tracks; give --track)")
        return 0
    import dataclasses

    import qsslap
    from qsslap.simulation.simulate import make_backend
    from qsslap.solver import kpis, native, passes
    from qsslap.solver.kpis import kpis_from_values
    from qsslap.solver.passes import MAX_SWEEPS, TOL
    from qsslap_vehicle import envelope

    car = qsslap.load_vehicle(args.vehicle)
    track = qsslap.load_track(args.track)
    ds = args.ds
    mesh = track.mesh(ds)
    t0 = time.perf_counter()
    res = qsslap.simulate(car, track, ds=ds)  # compiles (or loads the cache)
    ref_kpis = res.kpis
    res.channels  # noqa: B018
    first = time.perf_counter() - t0
    caps = make_backend(car)
    p = caps.p

    def plain_lap():
        m = track.mesh(ds)
        vlim = passes.corner_limits(p, envelope.corner_speed_limit_mps, m.curvature_1pm, m.grade_rad)
        start = int(np.argmin(vlim[:-1]))
        v, sweeps = passes.profile_closed(p, envelope.accel_available_mps2, envelope.decel_available_mps2, m.s_m,
                                          m.cell_curvature_1pm, m.grade_rad, vlim, start, TOL, MAX_SWEEPS)
        return m, v, vlim, passes.step_times(m.s_m, v), sweeps

    def plain_kpis():
        m, v, vlim, dt, sweeps = plain_lap()
        h, ax, nodes, wheel, res_work, drag_work, grade_work = kpis.native_nodes(
            p, m.s_m, m.curvature_1pm, m.cell_curvature_1pm, m.grade_rad, v, vlim, bool(m.closed), True)
        vals = kpis.kpi_values(h, dt, v, vlim, ax, m.curvature_1pm, m.cell_curvature_1pm, nodes[0], nodes[5],
                               nodes[6], nodes[7], nodes[12], wheel, res_work, drag_work, grade_work, 0, False,
                               len(p.gear_ratios), *kpis.regen_args(p, False))
        return kpis_from_values(np.asarray(vals, dtype=float), caps, p, None, sweeps)

    def passes_only():
        vlim = native.corner_limits(p, mesh.curvature_1pm, mesh.grade_rad)
        start = int(np.argmin(vlim[:-1]))
        v, _ = native.profile_closed(p, mesh.s_m, mesh.cell_curvature_1pm, mesh.grade_rad, vlim, start, TOL,
                                     MAX_SWEEPS)
        return native.step_times(mesh.s_m, v).sum()

    _, v_pl, _, dt_pl, _ = plain_lap()
    t_plain = float(np.cumsum(dt_pl)[-1])
    assert t_plain == res.lap_time, (t_plain, res.lap_time)
    k_plain = plain_kpis()
    bad = [k for k in ref_kpis if not abs(k_plain[k] - ref_kpis[k]) <= 1e-12 * abs(ref_kpis[k])]
    assert not bad, f"plain-Python KPIs differ: {bad}"

    # copies of the track, made before the timing (a copy's own checks of its segments are not the
    # mesh): each keeps no mesh and no segment table yet, as a track just loaded in a fresh process
    copies = [dataclasses.replace(track) for _ in range(7 * args.repeat + 8)]

    def fresh():
        return copies.pop()

    rows = [
        ("simulate(...).lap_time", lambda: qsslap.simulate(car, fresh(), ds=ds).lap_time, plain_lap, 1.5),
        ("simulate(...).kpis", lambda: qsslap.simulate(car, fresh(), ds=ds).kpis, plain_kpis, 2.0),
        ("simulate(...).channels", lambda: qsslap.simulate(car, fresh(), ds=ds).channels, None, None),
        ("Track.mesh(ds) of a fresh track", lambda: fresh().mesh(ds), None, 0.3),
        ("  .lap_time, the mesh kept", lambda: qsslap.simulate(car, track, ds=ds).lap_time, None, None),
        ("  .kpis, the mesh kept", lambda: qsslap.simulate(car, track, ds=ds).kpis, None, None),
        ("  .channels, the mesh kept", lambda: qsslap.simulate(car, track, ds=ds).channels, None, None),
    ]
    print(f"track {track.name}: {track.length:.2f} m, ds {ds} m, {mesh.n} nodes; vehicle {car.name}; "
          f"lap time {res.lap_time:.4f} s")
    print(f"first call (compile or load cache): {first * 1e3:.1f} ms wall")
    print(f"CPU time per call (process_time), {args.repeat} runs in turn (plain Python: {max(3, args.repeat // 20)}); "
          "the mesh is built inside every timed call (a fresh Track), except where it is kept")
    print(f"{'':34s} {'compiled min':>12s} {'median':>8s}   {'plain Python min':>16s} {'median':>8s}   "
          f"{'ratio':>6s}  target")
    plain_repeat = max(3, args.repeat // 20)
    fast = cpu([r[1] for r in rows] + [passes_only], args.repeat)
    plain = cpu([r[2] for r in rows if r[2] is not None], plain_repeat)
    for i, (name, _, plain_f, target) in enumerate(rows):
        f_min, f_med = fast[i]
        line = f"{name:34s} {f_min * 1e3:9.3f} ms {f_med * 1e3:8.3f}"
        if plain_f is not None:
            p_min, p_med = plain[i]
            line += f"   {p_min * 1e3:13.1f} ms {p_med * 1e3:8.1f}   {p_min / f_min:5.0f}x"
        elif target is not None:
            line += " " * 43
        if target is not None:
            line += f"  <= {target} ms: {'met' if f_min <= target * 1e-3 else 'NOT met'}"
        print(line)
    s_min, s_med = fast[-1]
    print(f"{'  the three passes alone (no mesh)':34s} {s_min * 1e3:9.3f} ms {s_med * 1e3:8.3f}")
    ratio = fast[0][0] / s_min
    print(f"a lap with its mesh built (a fresh track) / the passes alone: {ratio:.2f}x (min; median "
          f"{fast[0][1] / s_med:.2f}x), target <= 1.5x: {'met' if ratio <= 1.5 else 'NOT met'}")
    load_transfer_row(car, track, ds, args.repeat, fast[4][0])  # ".lap_time, the mesh kept"
    return 0


def load_transfer_row(car, track, ds, repeat, point_mass_s):
    """The same lap (mesh kept) with model = "load_transfer" (the car's own geometry if it has the model, else
    the ASSUMED RS8 geometry of vehicles/rs8_load_transfer.toml), against the point mass (target: within 3x)."""
    import qsslap

    if car["model"] == 0.0:
        geo = qsslap.load_vehicle(ROOT / "vehicles" / "rs8_load_transfer.toml")
        keys = [k for k in geo.values if k.startswith(("chassis.", "brakes.")) or k in (
            "model", "aero.balance_front", "drivetrain.layout", "tyre.ellipse_exponent")]
        car = car.replace({k: geo[k] for k in keys})
    qsslap.simulate(car, track, ds=ds)  # compiles the load-transfer branch (or loads the cache)
    (lt_min, lt_med), = cpu([lambda: qsslap.simulate(car, track, ds=ds).lap_time], repeat)
    ratio = lt_min / point_mass_s
    print(f"{'  .lap_time, load transfer':34s} {lt_min * 1e3:9.3f} ms {lt_med * 1e3:8.3f}   "
          f"{ratio:.2f}x the point mass (mesh kept)  <= 3x: {'met' if ratio <= 3.0 else 'NOT met'}")


if __name__ == "__main__":
    sys.exit(main())

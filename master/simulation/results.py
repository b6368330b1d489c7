"""The result of a run: channels at every node (a pandas DataFrame) and KPIs (a dict, SI).

Channel and KPI names carry their unit (``_s``, ``_m``, ``_mps``, ``_mps2``, ``_N``, ``_W``,
``_J``, ``_kg``, ``_radps``, ``_pct``; no suffix = dimensionless).  Display units (km/h, rpm,
kW, g) appear only in the command line's tables and plots.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:  # imported where the DataFrame is made: a run that shows no channel does not load pandas
    import pandas as pd

from ..model import vehicle_kpis as load_transfer
from ..model.quantities import CHANNEL, names, quantity

#: channel name -> description (units in the names), in the channels' order (:mod:`qsslap.model.quantities`)
CHANNELS = {name: quantity(name).description for name in names(CHANNEL)}

#: "no kept capability queries" (4 x 0) for the compiled node stage
_NO_QUERIES = np.empty((4, 0))


class Result:
    """One simulated run, as `qsslap.simulate` returns it.

    ``lap_time`` is known when the passes are done; ``kpis`` and ``channels`` are computed on first
    access and kept (the native backend's KPIs asked first take only the node rows a KPI reads, with
    the passes' own capability queries: the same figures as from the channels), so a caller that
    wants only the lap time pays only for the passes. A pickled Result carries its KPIs and
    channels, not the backend that made them.

    Parameters
    ----------
    lap_time : float
        The lap (or run) time [s].
    kpis : dict, optional
        The KPIs, where known already (else computed from ``solution`` on first access).
    channels : pandas.DataFrame, optional
        The channels, where known already (else computed from ``solution`` on first access).
    vehicle_name : str, default ""
        The car's name.
    track_name : str, default ""
        The track's name.
    compat : {None, "optimumlap"}, optional
        The numerics the run used.
    info : dict, optional
        About the run: its ``mesh`` (a `qsslap.Mesh`) and the step times ``dt_s`` [s] (an array).
    solution : qsslap.simulation.results.Solution, optional
        The solved profile the lazy ``kpis`` and ``channels`` are computed from (the library's).

    Attributes
    ----------
    lap_time : float
        The lap (or run) time [s].
    vehicle_name, track_name : str
        The car's and the track's names.
    compat : str or None
        The numerics the run used.
    info : dict
        About the run (``mesh``, ``dt_s``).
    """

    def __init__(self, lap_time: float, kpis: dict | None = None, channels: pd.DataFrame | None = None,
                 vehicle_name: str = "", track_name: str = "", compat: str | None = None, info: dict | None = None,
                 *, solution: Solution | None = None):
        self.lap_time = lap_time
        self.vehicle_name = vehicle_name
        self.track_name = track_name
        self.compat = compat
        self.info = {} if info is None else info
        self._solution = solution
        if kpis is not None:
            self.__dict__["kpis"] = kpis
        if channels is not None:
            self.__dict__["channels"] = channels

    @functools.cached_property
    def kpis(self) -> dict:
        """The run's KPIs: name -> value, SI, the unit in the name (README, "Python API"; docs/results.md).

        ``lap_time_s`` [s], ``distance_m`` [m], ``v_max_mps``, ``v_min_mps``, ``v_avg_mps``
        (distance / time) [m/s], ``ay_max_mps2`` [m/s^2] and ``ay_max_g``, ``ax_max_mps2`` (>= 0)
        and ``ax_min_mps2`` (<= 0) [m/s^2], ``gear_shifts``, the time shares ``time_*_pct`` [%],
        the energy balance ``*_energy_J`` [J], ``fuel_kg``, ``fuel_l``, ``co2_kg`` and, for
        electric cars, the battery's ``battery_*``.
        """
        return self._solution.kpis()

    @functools.cached_property
    def channels(self) -> pd.DataFrame:
        """The run's channels: one row per mesh node, one column per channel (SI, the unit in the name).

        ``s_m`` [m], ``t_s`` [s], ``v_mps``, ``v_limit_mps`` [m/s], ``ax_mps2``, ``ay_mps2``
        [m/s^2], ``curvature_1pm`` [1/m], ``gear``, ``engine_speed_radps`` [rad/s], ``torque_Nm``
        [N m], ``power_W`` [W], ``drag_N``, ``downforce_N``, ``normal_load_N`` [N], ``grip_used``,
        ``throttle``, ``brake`` [0..1], ``traction_limited``, ``fuel_rate_kgps`` [kg/s]
        (:data:`qsslap.simulation.results.CHANNELS` describes each).
        """
        return self._solution.channels()

    def channel_arrays(self) -> dict:
        """The channels as numpy arrays (the values of :attr:`channels`, without building the DataFrame: what
        the events read, so that a command that prints no channel does not load pandas).

        Returns
        -------
        dict
            Channel name -> numpy array, one value per mesh node, in the channels' order.
        """
        if "channels" in self.__dict__ or self._solution is None:
            return {name: self.channels[name].to_numpy() for name in self.channels.columns}
        return self._solution.channel_arrays()

    @property
    def lap_time_s(self) -> float:
        """The lap (or run) time [s]: ``lap_time``, named with its unit."""
        return self.lap_time

    def __getstate__(self):
        """Pickled with its KPIs and channels (computed now), not the backend that made them."""
        state = dict(self.__dict__)
        if self._solution is not None:
            state["kpis"], state["channels"] = self.kpis, self.channels
            state["_solution"] = None
        return state

    def __repr__(self):
        return (f"Result(lap_time={self.lap_time!r}, vehicle_name={self.vehicle_name!r}, "
                f"track_name={self.track_name!r}, compat={self.compat!r})")

    def to_csv(self, path, *, overwrite: bool = False) -> None:
        """Write the channels as CSV, with ``engine_speed_rpm`` beside ``engine_speed_radps``.

        Written by the one writer (`qsslap.io.outputs.atomic_write`): atomically, last, a FIFO or a
        device refused, no link followed.

        Parameters
        ----------
        path : str or os.PathLike
            The CSV file.
        overwrite : bool, default False
            Replace an existing file; else an existing ``path`` is refused.

        Raises
        ------
        qsslap.InputError
            ``path`` exists (without ``overwrite``), is not a regular file, or cannot be written.
        """
        from ..io.outputs import atomic_write, check_new

        if not overwrite:
            check_new(path)

        channels = self.channels
        if "engine_speed_radps" in channels:  # the display unit beside the SI column, for a spreadsheet
            from qsslap_vehicle.units import RADPS_TO_RPM

            channels = channels.copy()
            channels.insert(channels.columns.get_loc("engine_speed_radps") + 1, "engine_speed_rpm",
                            channels["engine_speed_radps"] * RADPS_TO_RPM)
        atomic_write(path, lambda f: channels.to_csv(f, index=False, float_format="%.10g"), what="channels",
                     text=True, replace=overwrite)


class Nodes(NamedTuple):
    """The per-node arrays of a solved profile that channels and KPIs are built from."""

    h: np.ndarray  #: step lengths [m]
    ax: np.ndarray  #: the acceleration channel [m/s^2]
    nodes: np.ndarray  #: rows kpis.NODE_ROWS x nodes
    wheel: np.ndarray  #: work at the wheels per step [J] (< 0: braking)
    res_work: np.ndarray  #: work of the resistance per step [J]
    drag_work: np.ndarray | None  #: of drag (default numerics)
    grade_work: np.ndarray | None  #: of the grade (default numerics)


class Solution:
    """A solved profile and what its channels and KPIs need: the backend, mesh, speeds, step times."""

    def __init__(self, caps, vehicle, mesh, v, vlim, dt, compat, sweeps, lowered=None, queries=None):
        self.caps, self.vehicle, self.mesh = caps, vehicle, mesh
        self.v, self.vlim, self.dt = v, vlim, dt
        self.compat, self.sweeps, self.lowered = compat, sweeps, lowered
        self.queries = queries  #: the native passes' kept capability queries (rec_fwd, rec_bwd), or None
        self._nodes = None

    @property
    def nodes(self) -> Nodes:
        if self._nodes is None:
            self._nodes = node_arrays(self.caps, self.mesh, self.v, self.vlim, self.compat, self.lowered)
        return self._nodes

    def channels(self) -> pd.DataFrame:
        ch = make_channels(self.mesh, self.v, self.vlim, self.dt, self.nodes)
        if load_transfer.is_load_transfer(self.vehicle):  # the load-transfer model's own, after the others
            import pandas as pd

            own = load_transfer.load_transfer_channels(self.vehicle.params(), ch, self.mesh.grade_rad)
            ch = pd.concat([ch, own], axis=1)
        return ch

    def channel_arrays(self) -> dict:
        """The channels every model has, as arrays (the load-transfer model's own: :meth:`channels`)."""
        return channel_arrays(self.mesh, self.v, self.vlim, self.dt, self.nodes)

    def kpi_nodes(self) -> Nodes:
        """The per-node arrays the KPIs read: :attr:`nodes` where they are built already; else, for the
        native backend, only the rows a KPI reads, from the passes' kept queries
        (:func:`qsslap.solver.kpis.native_nodes_rec`, as the batched solver: the same figures)."""
        from ..solver import kpis as K

        if self._nodes is not None or self.queries is None or not K.ENABLED:
            return self.nodes
        m = self.mesh
        return Nodes(*K.native_nodes_rec_c(self.caps.p, m.s_m, m.curvature_1pm, m.cell_curvature_1pm, m.grade_rad,
                                           self.v, self.vlim, bool(m.closed), False, *self.queries))

    def kpis(self) -> dict:
        from ..solver.kpis import kpis_from_values

        nd = self.kpi_nodes()
        p = _energy_params(self.caps, self.vehicle)
        vals = kpi_values(self.mesh, self.v, self.vlim, self.dt, nd, self.compat, self.caps.n_gears, p)
        kp = kpis_from_values(vals, self.caps, p, self.compat, self.sweeps)
        if load_transfer.is_load_transfer(self.vehicle):
            kp.update(load_transfer.load_transfer_kpis(self.channels()))
        return kp


def build_result(caps, vehicle, track, mesh, v, vlim, dt, *, compat, sweeps, lowered=None, queries=None) -> Result:
    """The result of a solved profile ``v`` with step times ``dt``: the lap time now, the
    channels and KPIs when first asked for (:class:`Solution`).

    Only the native backend is asked lazily: other backends (an FMU instance, which may be
    closed later) answer their queries here.
    """
    t_end = float(np.cumsum(dt)[-1]) if len(dt) else 0.0  # as the t_s channel
    sol = Solution(caps, vehicle, mesh, v, vlim, dt, compat, sweeps, lowered, queries)
    if getattr(caps, "backend", None) != "native":
        sol.nodes  # noqa: B018 - ask the backend now
    return Result(t_end, vehicle_name=getattr(vehicle, "name", ""), track_name=track.name, compat=compat,
                  info={"mesh": mesh, "dt_s": dt}, solution=sol)


def _accel_many(caps, v, k, g):
    many = getattr(caps, "accel_many", None)
    if many is not None:
        return np.asarray(many(v, k, g), dtype=float)
    return np.array([caps.accel(caps.p, a, b, c) for a, b, c in zip(v, k, g)])


def node_arrays(caps, mesh, v, vlim, compat=None, lowered=None) -> Nodes:
    """The per-node arrays of profile ``v``: the operating point and forces at every node, the
    acceleration channel and the work of each step.

    Default numerics, native backend: :func:`qsslap.solver.kpis.native_nodes` (compiled).
    Default numerics, any other backend: the same stages of :mod:`qsslap.solver.kpis` with the
    backend's answers (``accel_many``, ``operating_points``, ``forces``, ``resistance``).
    OptimumLap numerics: its export's acceleration channel (the Euler step that reached the
    node, or for nodes the braking pass lowered, the step that leaves it) and its "energy
    spent", (m a + drag) ds over the accelerating nodes; the throttle is 1 on the straights
    the forward pass reached uncapped.
    """
    from ..solver import kpis as K

    s, kappa, grade = mesh.s_m, mesh.curvature_1pm, mesh.grade_rad
    if compat is None and getattr(caps, "backend", None) == "native" and K.ENABLED:
        # native_nodes_rec with no kept queries is native_nodes: one compiled function (and one
        # first-run compile) for the KPIs and the channels
        h, ax, nodes, wheel, res_work, drag_work, grade_work = K.native_nodes_rec_c(
            caps.p, s, kappa, mesh.cell_curvature_1pm, grade, v, vlim, bool(mesh.closed), True, _NO_QUERIES,
            _NO_QUERIES)
        return Nodes(h, ax, nodes, wheel, res_work, drag_work, grade_work)
    if compat == "optimumlap":
        h = np.diff(s)
        ax = optimumlap_ax(v, h, lowered, v == vlim, mesh.closed)
        demand = ax
    else:
        h, ax, v_mid, g_mid = K.kinematics_c(s, v, grade, bool(mesh.closed))
        kc, g0 = mesh.cell_curvature_1pm, grade[:-1]
        a1 = _accel_many(caps, v[:-1], kc, g0)
        vm = K.midpoint_speeds_c(v, h, a1)
        a2 = _accel_many(caps, vm, kc, g0)
        demand, full = K.full_throttle_demand_c(v, h, a1, a2, ax)
        d1 = np.asarray(caps.decel_many(v[1:], kc, g0), dtype=float)
        vb = K.midpoint_speeds_c(v[1:], h, d1)
        braked = K.full_braking_steps_c(v, h, np.asarray(caps.decel_many(vb, kc, g0), dtype=float))
        vs = K.step_speeds_c(v, vlim, ax, K.forward_steps_c(v, h, a2), vm, braked, vb)
    op = caps.operating_points(v, kappa, grade, demand)
    drag, downforce, fz = caps.forces(v, grade)
    nodes = np.empty((len(K.NODE_ROWS), len(s)))
    nodes[:9] = [np.asarray(x, dtype=float) for x in op]
    nodes[9], nodes[10], nodes[11] = drag, downforce, fz
    throttle = nodes[5]
    if compat == "optimumlap":
        throttle[mesh.straight & (lowered == 0) & (v < vlim)] = 1.0
        nodes[12] = np.where(throttle >= 1.0 - 1e-9, 1.0, 0.0)
        wheel = np.where(ax[1:] > 0.0, caps.mass_kg * ax[1:] + drag[1:], 0.0) * h
        return Nodes(h, ax, nodes, wheel, np.zeros(len(h)), None, None)
    st = caps.operating_points(vs, kc, g0, ax[:-1])
    K.step_rows_c(nodes, np.array([np.asarray(st[r], dtype=float) for r in (5, 6, 7, 8)]), full, v,
                  bool(mesh.closed))
    res_mid = np.asarray(caps.resistance(v_mid, g_mid), dtype=float)
    drag_mid = np.asarray(caps.forces(v_mid, g_mid)[0], dtype=float)
    wheel, res_work, drag_work, grade_work = K.step_work_c(caps.mass_kg, ax, h, res_mid, drag_mid, g_mid)
    return Nodes(h, ax, nodes, wheel, res_work, drag_work, grade_work)


def make_channels(mesh, v, vlim, dt, nd: Nodes) -> pd.DataFrame:
    """The channels (:data:`CHANNELS`) as a DataFrame, one row per node."""
    import pandas as pd

    return pd.DataFrame(channel_arrays(mesh, v, vlim, dt, nd))


def channel_arrays(mesh, v, vlim, dt, nd: Nodes) -> dict:
    """The channels (:data:`CHANNELS`) as numpy arrays, name -> array, in the channels' order."""
    kappa = mesh.curvature_1pm
    r = nd.nodes
    t = np.concatenate(([0.0], np.cumsum(dt)))
    return ({
        "s_m": mesh.s_m, "t_s": t, "v_mps": v, "v_limit_mps": vlim, "ax_mps2": nd.ax, "ay_mps2": v * v * kappa,
        "curvature_1pm": kappa, "gear": r[0].astype(int), "engine_speed_radps": r[1], "torque_Nm": r[2],
        "power_W": r[3], "drag_N": r[9], "downforce_N": r[10], "normal_load_N": r[11], "grip_used": r[8],
        "throttle": r[5], "brake": r[6], "traction_limited": r[7], "fuel_rate_kgps": r[4],
    })


def kpi_values(mesh, v, vlim, dt, nd: Nodes, compat, n_gears, p) -> np.ndarray:
    """The KPI figures of :func:`qsslap.solver.kpis.kpi_values` for one run."""
    from ..solver import kpis as K

    zeros = nd.res_work if nd.drag_work is None else None
    drag_work = nd.drag_work if zeros is None else np.zeros(len(nd.h))
    grade_work = nd.grade_work if zeros is None else drag_work
    ol = compat == "optimumlap"
    kappa_step = mesh.curvature_1pm[1:] if ol else mesh.cell_curvature_1pm
    r = nd.nodes
    return K.kpi_values_c(nd.h, dt, v, vlim, nd.ax, mesh.curvature_1pm, kappa_step, r[0], r[5], r[6], r[7], r[12],
                          nd.wheel, nd.res_work, drag_work, grade_work, 1 if compat == "optimumlap" else 0,
                          compat == "optimumlap", int(n_gears),
                          *(float(x) for x in K.regen_args(p, compat == "optimumlap")))


def _energy_params(caps, vehicle):
    """The parameter record with the energy fields: the backend's own, else the vehicle's (None: defaults)."""
    from qsslap_vehicle.params import VehicleParams

    p = getattr(caps, "p", None)
    if isinstance(p, VehicleParams):
        return p
    if hasattr(vehicle, "params"):
        return vehicle.params()
    base = {f: 0.0 for f in VehicleParams._fields if f not in VehicleParams._field_defaults}
    base.update(drivetrain_efficiency=caps.efficiency, thermal_efficiency=caps.thermal_efficiency,
                fuel_energy_density_Jpkg=caps.fuel_energy_density_Jpkg, driven_weight_fraction=0.5)
    return VehicleParams(**base)


def optimumlap_ax(v, h, lowered, at_limit, closed):
    """OptimumLap's longitudinal acceleration channel [m/s^2].

    At a node the braking pass lowered: the braking step that leaves it,
    (v_i+1 - v_i) v_i+1 / ds; elsewhere the Euler step that reached it, (v_i - v_i-1) v_i-1 / ds.
    """
    n = len(v)
    ax = np.empty(n)
    fwd = (v[1:] - v[:-1]) * v[1:] / h  # leaving node i, braking form
    back = (v[1:] - v[:-1]) * v[:-1] / h  # reaching node i+1, driving form
    ax[1:] = back
    low = np.nonzero(lowered[:-1])[0]
    ax[low] = fwd[low]
    ax[at_limit] = 0.0
    if closed:
        ax[0] = ax[-1]
    elif not lowered[0]:
        ax[0] = back[0]
    return ax



"""Feed-forward + PI speed controller tracking the target profile by distance.

The command is one signed pedal value ``u`` in [-1, 1] (``throttle = max(u, 0)``,
``brake = max(-u, 0)``):

    u = u_ff(s_p) + kp_per_mps * (v_ref(s_p) - v) + ki_per_m * integral(v_ref - v) dt

* ``u_ff = throttle - brake`` of the QSS operating point at ``s_p``: the same physics gives
  the same acceleration where the car is on the profile (full throttle on the straights, full
  braking into the corners, the part throttle that holds the corner speed); with ``window_m``
  (the distance ``v * h`` the command acts over) the QSS pedal's distance-weighted mean over
  ``[s_p - window_m / 2, s_p + window_m / 2]``, so a braking point (or a corner exit) inside that
  interval gets the share of the step that lies beyond it rather than a whole step early or late;
* ``s_p = s + v * (delay_steps * h + lookahead_s)`` is the preview point: a Jacobi
  co-simulation applies a command computed from the state at t_k over [t_k+1, t_k+2], so
  the driver looks ``delay_steps = 1.5`` communication steps ``h`` ahead (the middle of the
  interval its command will act on), plus an optional ``lookahead_s``;
* the integral is clamped to ``integral_limit`` (in pedal units) against wind-up;
* braking reserve: ``v_ref(s_p)`` is the lowest target speed over ``[s_p, s_p + v * brake_lookahead_s]``,
  so the speed feedback lifts and brakes ``brake_lookahead_s`` earlier into each braking zone (0.01 s:
  the sampled car no longer enters the corners above the QSS speed; grip use <= 1.02).

Units: ``kp_per_mps`` pedal per m/s of speed error [s/m]; ``ki_per_m`` pedal per metre of
accumulated speed error [1/m]; ``lookahead_s`` [s]; ``delay_steps`` [communication steps];
``brake_lookahead_s`` [s].
"""

from __future__ import annotations

from dataclasses import dataclass

#: default parameters (no tuning needed on the bundled and OptimumLap tracks)
DEFAULTS = {
    "kp_per_mps": 1.0,  # [1/(m/s)] pedal per m/s of speed error
    "ki_per_m": 0.05,  # [1/m] pedal per metre of integrated speed error
    "integral_limit": 0.2,  # [1] largest pedal share of the integral term
    "lookahead_s": 0.0,  # [s] preview beyond the communication delay
    "delay_steps": 1.5,  # [1] communication steps between the state a command is computed from and its action
    "brake_lookahead_s": 0.01,  # [s] braking reserve: the reference is the lowest target speed this far ahead
}


@dataclass
class ControllerState:
    """What the controller carries from step to step."""

    integral_m: float = 0.0  #: integral of the speed error over time [m]


def preview_distance_m(v_mps: float, step_s: float, delay_steps: float, lookahead_s: float) -> float:
    """Distance ahead of the car [m] at which the profile is read: v * (delay_steps * h + lookahead_s)."""
    return max(v_mps, 0.0) * (delay_steps * step_s + lookahead_s)


def reference(profile, s_p_m: float, v_mps: float, *, brake_lookahead_s: float = 0.0, window_m: float = 0.0,
              **_) -> dict:
    """The profile at the preview point ``s_p_m`` with, as the target speed, the lowest target speed over
    the next ``v * brake_lookahead_s`` metres (a braking reserve: the speed feedback lifts and brakes that
    much earlier into a braking zone; 0 is the profile itself) and, when ``window_m`` [m] > 0, as the
    feed-forward pedal the QSS pedal's mean over the ``window_m`` centred on ``s_p_m``."""
    target = profile.at(s_p_m)
    if window_m > 0.0:
        u = profile.mean_pedal(s_p_m - 0.5 * window_m, s_p_m + 0.5 * window_m)
        target["throttle"], target["brake"] = max(u, 0.0), max(-u, 0.0)
    if brake_lookahead_s > 0.0:
        target["v_mps"] = profile.min_speed_mps(s_p_m, s_p_m + max(v_mps, 0.0) * brake_lookahead_s)
    return target


def pedal(u: float) -> tuple[float, float]:
    """(throttle, brake) in [0, 1] from the signed pedal command ``u``."""
    u = min(max(u, -1.0), 1.0)
    return (u, 0.0) if u >= 0.0 else (0.0, -u)


def command(target: dict, v_mps: float, state: ControllerState, dt_s: float, *, kp_per_mps: float,
            ki_per_m: float, integral_limit: float, **_) -> tuple[float, float, float]:
    """(throttle, brake, speed error [m/s]) for the profile values ``target`` (``Profile.at`` at the
    preview point) and the car's speed ``v_mps``; advances ``state.integral_m`` by ``dt_s`` [s]."""
    error = target["v_mps"] - v_mps
    if ki_per_m > 0.0:
        limit = integral_limit / ki_per_m
        state.integral_m = min(max(state.integral_m + error * dt_s, -limit), limit)
    u = target["throttle"] - target["brake"] + kp_per_mps * error + ki_per_m * state.integral_m
    throttle, brake = pedal(u)
    return throttle, brake, error


def drive(profile, s_m: float, v_mps: float, state: ControllerState, step_s: float, dt_s: float,
          **gains) -> tuple[float, float, float, dict]:
    """One command of the driver for the car at ``s_m`` [m], ``v_mps`` [m/s] with communication step
    ``step_s`` [s]: (throttle, brake, speed error [m/s], the profile values at the preview point).
    The preview point is ``s + v * (delay_steps * h + lookahead_s)``, the feed-forward pedal the QSS
    pedal's mean over the ``v * h`` metres the command acts on; advances ``state`` by ``dt_s`` [s]."""
    ahead = s_m + preview_distance_m(v_mps, step_s, gains["delay_steps"], gains["lookahead_s"])
    target = reference(profile, ahead, v_mps, window_m=max(v_mps, 0.0) * step_s, **gains)
    throttle, brake, error = command(target, v_mps, state, dt_s, **gains)
    return throttle, brake, error, target

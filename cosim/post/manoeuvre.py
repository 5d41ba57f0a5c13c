r"""Metrics of a depth manoeuvre: how z follows the commanded depth ``z_ref``.

The manoeuvre is read off the recorded command alone. In the window [t_from, t_to], z_i is
z_ref at the first sample and z_f at the last, Delta = z_f - z_i the commanded change, t_m the
first sample where z_ref differs from z_i (the command's start) and t_c the first sample from
which z_ref stays within 2 % of its largest excursion from z_f (the end of a ramp, t_m for a
step, where a prefiltered command has nearly arrived). With e = z - z_ref:

* ``rise_time_z``: from the first time z has covered 10 % of Delta to the first time it has
  covered 90 % (after t_m; sample times linearly interpolated), as MATLAB's ``stepinfo``.
* ``overshoot_z``: 100 max((z - z_f) / Delta, 0) over t >= t_m: how far z goes past the final
  command, in % of the change (``stepinfo``'s Overshoot against the command, not the response).
* ``settling_time_z``: the time after t_m of the last exit of |e| from a band of 2 % of |Delta|
  (interpolated as the other settling times); the window's remaining length when z is outside it
  at the end, as for a sea that never settles.
* ``steady_error_z``: the mean of e over the last fifth of [t_c, t_to]: what is left when the
  command has stopped moving, averaged over waves. Without a command (z_ref = 0) it is the
  steady depth offset of depth keeping, over the window's last fifth.
* ``rms_error_z``: the root mean square of e over the window (``rms_z`` without a command).
* ``max_abs_theta_manoeuvre``: the largest |theta| from t_m to the later of t_c and
  t_m + settling_time_z.

Metrics that need a change (Delta != 0) are nan without one.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["BAND_FRACTION", "MANOEUVRE_METRICS", "MANOEUVRE_SUMMARY", "STEADY_FRACTION", "manoeuvre_metrics"]

#: The settling band, as a fraction of the commanded change.
BAND_FRACTION = 0.02
#: The rise: from 10 % to 90 % of the change.
RISE_LIMITS = (0.1, 0.9)
#: The part of the time after the command's last change over which the steady error is averaged.
STEADY_FRACTION = 0.2

#: What a run or a batch of depth manoeuvres shows first (``cosim run``'s line, ``cosim report``'s
#: figures): how z followed the command, and the fin's effort and saturation.
MANOEUVRE_SUMMARY: tuple[str, ...] = (
    "rise_time_z",
    "overshoot_z",
    "settling_time_z",
    "steady_error_z",
    "rms_error_z",
    "max_abs_theta_manoeuvre",
    "rms_delta_s",
    "fraction_saturated_delta_s",
)
#: Every key of :func:`manoeuvre_metrics`, with its meaning.
MANOEUVRE_METRICS: dict[str, str] = {
    "rise_time_z": "time from 10 % to 90 % of the commanded depth change [s] (nan without a change)",
    "overshoot_z": "largest excursion of z past the final commanded depth, in % of the change (nan without a change)",
    "steady_error_z": "mean of z - z_ref over the last fifth of the time after the command has arrived [m]",
    "rms_error_z": "root mean square of z - z_ref [m]",
    "max_abs_theta_manoeuvre": "max |theta| from the command's start until it has arrived and z has settled [rad] (nan without a change)",
}


def _first_crossing(t: np.ndarray, progress: np.ndarray, level: float) -> float:
    """The first time ``progress`` reaches ``level``, linearly interpolated (nan: never)."""
    reached = np.flatnonzero(progress >= level)
    if reached.size == 0:
        return math.nan
    k = int(reached[0])
    if k == 0 or progress[k] == progress[k - 1]:
        return float(t[k])
    frac = (level - progress[k - 1]) / (progress[k] - progress[k - 1])
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def _last_exit(t: np.ndarray, deviation: np.ndarray, band: float) -> float:
    """The time of the last exit of ``deviation`` from [0, band], interpolated; t[0] if never
    outside, t[-1] if outside at the end."""
    outside = np.flatnonzero(deviation > band)
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1])
    if k == len(t) - 1:
        return float(t[-1])
    frac = (deviation[k] - band) / (deviation[k] - deviation[k + 1])
    return float(t[k] + frac * (t[k + 1] - t[k]))


def _mean(t: np.ndarray, y: np.ndarray) -> float:
    if len(t) < 2:
        return float(y[-1])
    return float(np.trapezoid(y, t) / (t[-1] - t[0]))


def manoeuvre_metrics(
    t: np.ndarray, z: np.ndarray, *, z_ref: np.ndarray | None = None, theta: np.ndarray | None = None, band: float | None = None
) -> dict[str, float]:
    """The metrics of :data:`MANOEUVRE_METRICS` of one window's samples, and ``settling_time_z``
    against the command (nan without a commanded change).

    Parameters
    ----------
    t, z
        Sample times and depths (relative to the operating point).
    z_ref
        The commanded depth at the same samples (None: 0, no command).
    theta
        Pitch at the same samples (None: ``max_abs_theta_manoeuvre`` is nan).
    band
        Absolute settling band [m] (default 2 % of the commanded change).
    """
    t, z = np.asarray(t, dtype=float), np.asarray(z, dtype=float)
    command = np.zeros_like(z) if z_ref is None else np.asarray(z_ref, dtype=float)
    error = z - command
    duration = float(t[-1] - t[0])
    out = dict.fromkeys(MANOEUVRE_METRICS, math.nan)
    out["settling_time_z"] = math.nan
    out["rms_error_z"] = math.sqrt(float(np.trapezoid(error * error, t)) / duration)
    changes = np.flatnonzero(np.diff(command) != 0.0) + 1  # samples where the command differs from the one before
    start = int(changes[0]) if changes.size else 0
    # The command has stopped moving once it stays within the band of its final value (a
    # prefiltered command approaches it for ever), the band taken of its largest excursion.
    excursion = np.abs(command - command[-1])
    moving = np.flatnonzero(excursion > BAND_FRACTION * float(excursion.max())) if excursion.max() > 0.0 else np.zeros(0, dtype=int)
    settled_from = int(moving[-1]) + 1 if moving.size else 0
    tail = t >= t[-1] - STEADY_FRACTION * (t[-1] - t[min(settled_from, len(t) - 1)])
    out["steady_error_z"] = _mean(t[tail], error[tail])
    change = float(command[-1] - command[0])
    if not changes.size or change == 0.0:
        return out
    after = slice(start, None)
    t_m = float(t[start])
    progress = (z[after] - command[0]) / change
    low, high = (_first_crossing(t[after], progress, level) for level in RISE_LIMITS)
    out["rise_time_z"] = high - low
    out["overshoot_z"] = 100.0 * max(float(np.max((z[after] - command[-1]) / change)), 0.0)
    limit = BAND_FRACTION * abs(change) if band is None else float(band)
    settling = _last_exit(t[after], np.abs(error[after]), limit) - t_m
    out["settling_time_z"] = settling
    if theta is not None:
        during = (t >= t_m) & (t <= max(t_m + settling, float(t[min(settled_from, len(t) - 1)])))
        out["max_abs_theta_manoeuvre"] = float(np.max(np.abs(np.asarray(theta, dtype=float)[during])))
    return out

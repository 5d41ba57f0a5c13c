"""The depth law of fmus/common/depth_law.h against the equations of its header, written again
here in Python, step by step, for every feedforward mode and integral mode; and the property the
anti-windup study chooses by: SCALE and BACK_CALCULATION move the fin continuously as the
feedback crosses the limit, DROP and PRIORITY jump."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from cosim.control.law import FEEDFORWARD_MODES, INTEGRAL_MODES, LawSpec, law_structures
from cosim.native import depth_law_step

LIMIT, H, T = 0.25, 0.01, 0.2


def _sat(u: float, limit: float | None) -> float:
    return u if limit is None else min(max(u, -limit), limit)


class ReferenceLaw:
    """The header's equations, one step at a time."""

    def __init__(self, spec: LawSpec) -> None:
        self.spec, self.eta, self.b, self.previous = spec, 0.0, 0.0, 0.0

    def step(self, v: np.ndarray) -> float:
        s = self.spec
        n_x, n_ff = np.size(s.K), np.size(s.K_ff)
        x, ff_in, track = v[:n_x], v[n_x : n_x + n_ff], v[n_x + n_ff :]
        fb = float(-np.ravel(s.K) @ x - np.ravel(s.K_track) @ track - s.k_i * self.eta)
        ff = float(-np.ravel(s.K_ff) @ ff_in)
        L = s.limit
        want = fb + ff
        room = None if L is None else L - abs(_sat(fb, L))
        mode = s.feedforward_mode
        if mode == "none" or L is None:
            command = want
        elif mode == "drop":
            command = fb if abs(want) > L else want
        elif mode == "priority":
            command = fb if abs(fb) >= L else want
        elif mode == "scale":
            command = fb + min(max(ff, -room), room)
        else:
            command = want - self.b
            self.b += H / s.tracking_time * ((ff if abs(fb) >= L else 0.0) - self.b)
        u = _sat(command, L)
        if s.rate is not None:
            u = min(max(u, self.previous - s.rate * H), self.previous + s.rate * H)
        if s.k_i:
            error = v[3] - (v[n_x + n_ff + s.reference_index] if s.reference_index is not None else 0.0)
            if s.integral_mode == "back_calculation":
                self.eta += H * (error + (command - u) / (s.k_i * s.tracking_time))
            elif s.integral_mode == "conditional":
                further = (command > u and -s.k_i * error > 0) or (command < u and -s.k_i * error < 0)
                if not (u != command and further):
                    self.eta += H * error
            else:
                self.eta += H * error
        self.previous = u
        return u


class CompiledLaw:
    def __init__(self, spec: LawSpec) -> None:
        self.law, self.state, self.gains = law_structures(spec)
        self.function = depth_law_step()

    def step(self, v: np.ndarray) -> float:
        v = np.ascontiguousarray(v, dtype=np.float64)
        return float(self.function(ctypes.addressof(self.law), ctypes.addressof(self.state), v.ctypes.data))


def _spec(mode: str, integral: str, *, rate: float | None = None, k_i: float = 0.0) -> LawSpec:
    return LawSpec(
        K=np.array([0.3, 1.2, 2.0, 0.4]),
        K_ff=np.array([0.9, -0.5]),
        K_track=np.array([-0.4, 0.1]),
        k_i=k_i,
        limit=LIMIT,
        rate=rate,
        h=H,
        feedforward_mode=mode,  # type: ignore[arg-type]
        integral_mode=integral,  # type: ignore[arg-type]
        tracking_time=T,
        reference_index=0,
    )


@pytest.mark.parametrize("mode", list(FEEDFORWARD_MODES))
@pytest.mark.parametrize("integral", list(INTEGRAL_MODES))
def test_every_mode_is_the_headers_equations(mode, integral):
    rng = np.random.default_rng(7)
    spec = _spec(mode, integral, rate=2.0 if mode == "scale" else None, k_i=0.3)
    compiled, reference = CompiledLaw(spec), ReferenceLaw(spec)
    # A mean-reverting walk through states that saturate the fin often, in both directions.
    v = np.zeros(8)
    commands = []
    for _ in range(3000):
        v = 0.97 * v + rng.normal(scale=0.03, size=8)
        u = compiled.step(v)
        assert u == pytest.approx(reference.step(v), abs=1e-12)
        commands.append(u)
    commands = np.array(commands)
    assert (np.abs(commands) >= LIMIT - 1e-15).mean() > 0.1 and (np.abs(commands) < LIMIT).mean() > 0.1


def _sweep_feedback(mode: str) -> np.ndarray:
    """The fin as the feedback crosses the limit with a feedforward that opposes it."""
    spec = LawSpec(K=np.array([-1.0, 0, 0, 0]), K_ff=np.array([1.0]), limit=LIMIT, h=H, feedforward_mode=mode, tracking_time=T)  # type: ignore[arg-type]
    law = CompiledLaw(spec)
    return np.array([law.step(np.array([fb, 0, 0, 0, 0.4])) for fb in np.linspace(0.0, 2 * LIMIT, 2001)])


@pytest.mark.parametrize("mode, continuous", [("scale", True), ("back_calculation", True), ("drop", False), ("priority", False)])
def test_scale_and_back_calculation_move_the_fin_continuously(mode, continuous):
    # The feedback moves by 2.5e-4 a step; a continuous law moves the fin by a few times that (back
    # calculation by at most h / T of the feedforward, 0.02), a switching one by the feedforward, 0.4.
    jumps = np.abs(np.diff(_sweep_feedback(mode)))
    assert (jumps.max() < 0.05) == continuous, f"largest step {jumps.max():.3g}"


@pytest.mark.parametrize("mode", list(FEEDFORWARD_MODES))
def test_the_integral_stops_while_the_fin_is_held_whatever_the_feedforward_does(mode):
    # A depth error that the fin cannot remove (the feedback beyond the limit for 2000 steps): with
    # conditional integration the integral must not grow in the direction that drives the fin
    # further into its limit, whichever way the feedforward yields.
    spec = LawSpec(
        K=np.array([0.0, 0.0, 0.0, 1.0]),
        K_ff=np.array([1.0]),
        k_i=0.5,
        limit=LIMIT,
        h=H,
        feedforward_mode=mode,  # type: ignore[arg-type]
        integral_mode="conditional",
        tracking_time=T,
    )
    law = CompiledLaw(spec)
    for _ in range(2000):
        law.step(np.array([0.0, 0.0, 0.0, 2.0, 0.1]))  # z = 2 m: u_fb = -2 - k_i eta, far below -L
    assert law.state.eta == 0.0

r"""The headline metrics of a run, summed block by block as its rows come.

:class:`HeadlineSums` is a row sink (:class:`cosim.sim.recording.RowSink`) of the columns ``time,
w, q, theta, z, delta_s`` (those a run has): it keeps the integrals, extremes and last values the
headline metrics are made of, never the rows, so a streamed run's memory stays flat however long
it runs. :func:`cosim.post.metrics.headline_metrics` feeds it a result's window in one block: the
same formulas whether the rows come from a file or from a run (``docs/results.md``).

Each integral is the one of :mod:`cosim.post.metrics`, taken over each block with the last row of
the block before prepended, and the blocks' parts added up: the trapezoidal rule for the states,
exact sums over the steps for the zero-order-hold fin, :math:`\sum_k u_k (t_{k+1} - t_k)`. Only
the order of the additions differs from one pass over the whole window, so the values agree to
rounding.

The manoeuvre's metrics (:mod:`cosim.post.manoeuvre`) take the integral of the squared error
z - z_ref as the rows come; the rest is measured by
:func:`~cosim.post.manoeuvre.manoeuvre_metrics` itself at the end, on the first row and the rows
it reads: while the command has not changed, the time and error of the last fifth of the run
(the steady error's window, which only moves on: 3.2 bytes a row); from the command's first
change on, every row's time, z, z_ref and theta (the rise, the overshoot, the settling against
the command, the pitch until then). A run whose depth command changes therefore keeps those four
columns from the change on.

The settling time needs the last exit of a signal from a band around its final value, which is
known only at the end. That exit is a sample above (or below) every later sample: once its final
value c and band L are known, the last sample with y - c > L is one that exceeds all later
samples (all later ones are at most c + L). So each signal keeps its *suffix records*: the samples
that exceed every later one, and those that fall below every later one, each with the sample after
it for the interpolation. A new block drops the records it exceeds (or undercuts). They are few
once a signal oscillates (a new crest drops the lower ones before it); a monotone stretch (a
transient decaying without overshoot) keeps a record per sample while it lasts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from cosim.contract import FIN, FIN_APPLIED, REFERENCE, STATES
from cosim.errors import ResultError

__all__ = ["HEADLINE_COLUMNS", "HeadlineSums"]

#: The columns the headline metrics read, ``time`` first (those of them a run records).
HEADLINE_COLUMNS: tuple[str, ...] = ("time", *STATES, FIN, FIN_APPLIED, REFERENCE)
#: Signals whose error figures (iae ... settling_time) are headline metrics; w and q give rms and max_abs.
_ERROR_SIGNALS = ("z", "theta", "w", "q")
_SETTLED = ("z", "theta")


def _trapezoid(y: np.ndarray, x: np.ndarray) -> float:
    # numpy's trapezoid is scipy.integrate.trapezoid (the same formula, the same bits) without
    # the third of a second scipy.integrate takes to import.
    return float(np.trapezoid(y, x))


@dataclass
class _Records:
    """The samples of a signal beyond every later sample (above them, or below them when
    ``lower``), in the order they came: chunks of rows [run index, value, time, next value, next
    time], one chunk per block, their values strictly decreasing (increasing when ``lower``)."""

    lower: bool
    chunks: list[np.ndarray] = field(default_factory=list)
    waiting: bool = False  # the last entry's next sample is the first of the next block

    def add(self, first: int, t: np.ndarray, y: np.ndarray) -> None:
        """Take a block: samples ``first`` .. of the run, at times ``t``."""
        v = -y if self.lower else y  # below every later sample: above it, negated (exactly)
        if self.waiting:
            self.chunks[-1][-1, 3:5] = (y[0], t[0])
            self.waiting = False
        # Drop the records the block reaches: a tail of the entries, their values decreasing.
        top = float(v.max())
        while self.chunks:
            last = self.chunks[-1]
            values = -last[:, 1] if self.lower else last[:, 1]
            keep = int(np.searchsorted(-values, -top, side="left"))  # how many stay above top
            if keep == len(last):
                break
            if keep:
                self.chunks[-1] = last[:keep]
                break
            self.chunks.pop()
        # Within the block: v[i] above the largest of v[i + 1:] (nothing after the last sample).
        after = np.empty_like(v)
        after[:-1] = np.maximum.accumulate(v[::-1])[::-1][1:]
        after[-1] = -np.inf
        at = np.flatnonzero(v > after)
        following = np.minimum(at + 1, len(y) - 1)
        inside = at + 1 < len(y)
        chunk = np.column_stack(
            [first + at, y[at], t[at], np.where(inside, y[following], np.nan), np.where(inside, t[following], np.nan)]
        ).astype(np.float64)
        self.chunks.append(chunk)
        self.waiting = True  # the block's last sample is always a record

    def last_outside(self, final: float, limit: float) -> np.ndarray | None:
        """The latest entry whose distance from ``final`` exceeds ``limit``, None if none does.

        The entries' distances shrink with their order (each is beyond every later one), so it is
        the last of a leading run of entries outside the band."""
        for chunk in reversed(self.chunks):
            outside = np.flatnonzero(np.abs(chunk[:, 1] - final) > limit)
            if outside.size:
                return chunk[int(outside[-1])]
        return None


@dataclass
class _SignalSums:
    """A continuous signal's integrals (trapezoidal rule) and extremes."""

    settles: bool
    iae: float = 0.0
    ise: float = 0.0
    itae: float = 0.0
    max_abs: float = -math.inf
    smallest: float = math.inf
    largest: float = -math.inf
    final: float = math.nan
    finite: bool = True
    above: _Records = field(default_factory=lambda: _Records(lower=False))
    below: _Records = field(default_factory=lambda: _Records(lower=True))

    def add(self, t: np.ndarray, s: np.ndarray, y: np.ndarray, *, first: int, new: slice) -> None:
        """Take a block: ``t``, ``s = t - t_0`` and ``y`` with the row before it prepended (if any);
        ``new`` are the block's own rows, samples ``first`` .. of the run."""
        a = np.abs(y)
        self.ise += _trapezoid(y * y, t)
        self.max_abs = float(np.maximum(self.max_abs, a.max()))  # NaN stays NaN, as in one pass
        self.final = float(y[-1])
        if not self.settles:
            return  # w and q: their rms and max_abs only
        self.iae += _trapezoid(a, t)
        self.itae += _trapezoid(s * a, s)
        if not self.finite:
            return
        own = y[new]
        if not np.isfinite(own).all():
            self.finite = False  # the band is then NaN or infinite: never left (settling time 0)
            return
        self.smallest, self.largest = min(self.smallest, float(own.min())), max(self.largest, float(own.max()))
        for records in (self.above, self.below):
            records.add(first, t[new], own)

    def settling_time(self, start: float) -> float:
        """:func:`cosim.post.metrics.signal_metrics`'s settling time: after ``start``, the last exit
        of |y - final| from 2 % of its largest value, interpolated linearly between samples."""
        if not self.finite:
            return 0.0
        from cosim.post.metrics import DEFAULT_BAND_FRACTION

        final = self.final
        # max |y_k - final|: the float difference is monotone in y_k, so it is at an extreme.
        limit = DEFAULT_BAND_FRACTION * max(abs(self.largest - final), abs(self.smallest - final))
        found = [e for e in (self.above.last_outside(final, limit), self.below.last_outside(final, limit)) if e is not None]
        if not found:
            return 0.0
        _, y_k, t_k, y_next, t_next = (float(x) for x in max(found, key=lambda e: e[0]))
        dev_k, dev_next = abs(y_k - final), abs(y_next - final)
        frac = (dev_k - limit) / (dev_k - dev_next)
        return float(t_k + frac * (t_next - t_k) - start)


@dataclass
class _ManoeuvreSums:
    """What :func:`~cosim.post.manoeuvre.manoeuvre_metrics` needs of a run's rows, as they come."""

    first: np.ndarray  # the first row: time, z, z_ref, theta
    squared_error: float = 0.0  # the integral of (z - z_ref)^2
    changed: bool = False  # the command has changed: every row is kept from then on
    #: Blocks of (time, z - z_ref) while the command has not changed (the steady error's window),
    #: of (time, z, z_ref, theta) from its first change on.
    kept: list[np.ndarray] = field(default_factory=list)

    def add(self, t: np.ndarray, rows: np.ndarray, *, new: slice) -> None:
        """Take a block of rows (time, z, z_ref, theta), the row before prepended (if any)."""
        error = rows[:, 1] - rows[:, 2]
        self.squared_error += _trapezoid(error * error, t)
        own = rows[new]
        if not self.changed:
            # The first sample whose command differs from the one before it: the command's start.
            changes = np.flatnonzero(np.diff(rows[:, 2]) != 0.0) + 1 - (len(rows) - len(own))
            if changes.size:
                self.changed, self.kept = True, []
                own = own[int(changes[0]) :]
        if self.changed:
            self.kept.append(own.copy())
            return
        self.kept.append(np.column_stack([own[:, 0], error[new]]))
        # The steady error's window, t >= t_N - 0.2 (t_N - t_0), only moves on: blocks that end
        # before where it starts now are never needed.
        from cosim.post.manoeuvre import STEADY_FRACTION

        now = float(own[-1, 0])
        start = now - STEADY_FRACTION * (now - float(self.first[0]))
        while len(self.kept) > 1 and float(self.kept[0][-1, 0]) < start:
            self.kept.pop(0)

    def metrics(self, duration: float, *, command: bool, theta: bool) -> dict[str, float]:
        from cosim.post.manoeuvre import manoeuvre_metrics

        # The first row leads, once: the command's first value and the run's start are read there.
        first = self.first if self.changed else np.array([self.first[0], self.first[1] - self.first[2]])
        head = [] if self.kept and self.kept[0][0, 0] == first[0] else [first[None, :]]
        rows = np.concatenate([*head, *self.kept])
        if self.changed:
            found = manoeuvre_metrics(rows[:, 0], rows[:, 1], z_ref=rows[:, 2] if command else None, theta=rows[:, 3] if theta else None)
        else:  # the error itself, against no command: e - 0 is e, and no change is measured
            found = manoeuvre_metrics(rows[:, 0], rows[:, 1])
        found["rms_error_z"] = math.sqrt(self.squared_error / duration)  # over the whole run
        return found


class HeadlineSums:
    """:func:`cosim.post.metrics.headline_metrics` of rows that come block by block (a row sink).

    Parameters
    ----------
    columns
        The names of a block's columns: ``time`` first, then any of w, q, theta, z, delta_s,
        delta_s_applied, z_ref (others are ignored).
    Q, R, alpha
        The cost's weights (4 x 4 and 1 x 1, already checked) and stability degree; None: that
        cost is not computed (nan).
    fin_limit
        The fin limit of ``fraction_saturated_delta_s``: a positive angle, None for no limit, nan
        when not known; the steps the plant held the fin short of the command (its
        ``delta_s_applied``) count too, and without that column an unknown limit gives nan.
    start
        The paper's initial time t_0 of the discounted cost, e^{2 alpha (t - t_0)}; default the
        first row's time.
    """

    def __init__(
        self,
        columns: Sequence[str],
        *,
        Q: np.ndarray | None = None,
        R: np.ndarray | None = None,
        alpha: float | None = None,
        fin_limit: float | None = math.nan,
        start: float | None = None,
    ) -> None:
        names = list(columns)
        if not names or names[0] != "time":
            raise ValueError(f"HeadlineSums: the first column must be 'time', found {names[:1]}")
        self._at = {name: i for i, name in enumerate(names)}
        self._signals = {s: _SignalSums(settles=s in _SETTLED) for s in _ERROR_SIGNALS if s in self._at}
        self._fin = FIN in self._at
        self._applied = self._fin and FIN_APPLIED in self._at
        self._fin_limit = fin_limit
        self._manoeuvre: _ManoeuvreSums | None = None  # made from the first row, when z is recorded
        self._costs = Q is not None and R is not None and all(s in self._at for s in STATES)
        self._Q, self._R, self._alpha = Q, R, alpha
        self._start = start
        self._previous: np.ndarray | None = None  # the last row of the block before
        self._t0 = math.nan
        self.rows = 0
        # The fin (zero-order hold): sums over the steps, extremes over the samples.
        self._u2dt = self._rate2dt = self._variation = self._saturated = 0.0
        self._max_u = self._max_rate = -math.inf
        # The costs: integrals of x'Qx (trapezoid) and u'Ru (per step), plain and discounted.
        self._state = self._input = self._weighted_state = self._weighted_input = 0.0

    def write(self, rows: np.ndarray) -> None:
        """Take a block of rows (the columns given); the array may be reused afterwards."""
        if not len(rows):
            return
        block = rows if self._previous is None else np.concatenate([self._previous[None, :], rows])
        new = slice(block.shape[0] - rows.shape[0], None)
        first = self.rows
        if self._previous is None:
            self._t0 = float(rows[0, 0])
            if self._start is None:
                self._start = self._t0
            if "z" in self._at:
                self._manoeuvre = _ManoeuvreSums(self._manoeuvre_columns(rows[:1])[0].copy())
        t = block[:, 0]
        s = t - self._t0
        for name, sums in self._signals.items():
            sums.add(t, s, block[:, self._at[name]], first=first, new=new)
        if len(block) > 1 and (self._fin or self._costs):
            self._steps(t, block)
        if self._fin:
            self._max_u = float(np.maximum(self._max_u, np.abs(rows[:, self._at[FIN]]).max()))
        if self._manoeuvre is not None:
            self._manoeuvre.add(t, self._manoeuvre_columns(block), new=new)
        self._previous = rows[-1].copy()
        self.rows += len(rows)

    def _manoeuvre_columns(self, block: np.ndarray) -> np.ndarray:
        """time, z, z_ref and theta of a block (z_ref 0 and theta nan when not recorded)."""
        n = len(block)
        command = block[:, self._at[REFERENCE]] if REFERENCE in self._at else np.zeros(n)
        theta = block[:, self._at["theta"]] if "theta" in self._at else np.full(n, math.nan)
        return np.column_stack([block[:, 0], block[:, self._at["z"]], command, theta])

    def _steps(self, t: np.ndarray, block: np.ndarray) -> None:
        """The sums over the steps of a block (its first row being the one before, if any)."""
        dt = np.diff(t)
        u = block[:, self._at[FIN]] if self._fin else np.zeros_like(t)
        if self._fin:
            from cosim.post.metrics import SATURATION_TOLERANCE

            du = np.diff(u)
            rate = du / dt
            self._u2dt += float(np.dot((u * u)[:-1], dt))
            self._rate2dt += float(np.dot(rate * rate, dt))
            self._max_rate = float(np.maximum(self._max_rate, np.abs(rate).max()))
            self._variation += float(np.abs(du).sum())
            limit = self._fin_limit
            saturated = np.zeros(len(dt), dtype=bool)
            if limit is not None and not math.isnan(limit):
                saturated |= np.abs(u[:-1]) >= limit * (1.0 - SATURATION_TOLERANCE)
            if self._applied:  # the plant held the fin short of the command over the step
                applied = block[:, self._at[FIN_APPLIED]]
                saturated |= np.abs(applied[1:]) < np.abs(u[:-1]) * (1.0 - SATURATION_TOLERANCE)
            self._saturated += float(np.dot(saturated, dt))
        if not self._costs:
            return
        assert self._Q is not None and self._R is not None
        x = np.column_stack([block[:, self._at[name]] for name in STATES])
        xqx = np.einsum("ki,ij,kj->k", x, self._Q, x)
        uru = self._R[0, 0] * u * u
        self._state += _trapezoid(xqx, t)
        self._input += float(np.dot(uru[:-1], dt))
        alpha = self._alpha
        if alpha is None:
            return
        assert self._start is not None
        with np.errstate(over="ignore"):  # a persistent sea makes J grow as e^{2 alpha T}
            weight = np.exp(2.0 * alpha * (t - self._start))
            self._weighted_state += _trapezoid(weight * xqx, t)
            # u is constant over each step, so its weight integrates exactly:
            # int_{t_k}^{t_k+1} e^{2 alpha s} ds = e^{2 alpha s_k} expm1(2 alpha dt_k) / (2 alpha).
            step_weight = dt if alpha == 0.0 else weight[:-1] * np.expm1(2.0 * alpha * dt) / (2.0 * alpha)
            self._weighted_input += float(np.dot(uru[:-1], step_weight))

    def metrics(self) -> dict[str, float]:
        """Every key of :data:`cosim.post.metrics.HEADLINE_METRICS`, in its order (nan where the
        rows lack what a metric needs)."""
        from cosim.post.metrics import HEADLINE_METRICS

        if self.rows < 2 or self._previous is None:
            raise ResultError(f"the headline metrics need at least 2 samples, found {self.rows}")
        out = dict.fromkeys(HEADLINE_METRICS, math.nan)
        duration = float(self._previous[0] - self._t0)
        for name, sums in self._signals.items():
            values = {"rms": math.sqrt(sums.ise / duration), "max_abs": sums.max_abs}
            if sums.settles:  # z and theta: every figure of signal_metrics
                values.update(iae=sums.iae, ise=sums.ise, itae=sums.itae, final=sums.final, settling_time=sums.settling_time(self._t0))
            out.update({f"{metric}_{name}": value for metric, value in values.items() if f"{metric}_{name}" in out})
        if self._manoeuvre is not None:
            found = self._manoeuvre.metrics(duration, command=REFERENCE in self._at, theta="theta" in self._at)
            if math.isnan(found["settling_time_z"]):
                del found["settling_time_z"]  # no commanded change: z's own settling time stays
            out.update(found)
        if self._fin:
            limit = self._fin_limit
            unknown = limit is not None and math.isnan(limit) and not self._applied
            fraction = math.nan if unknown else self._saturated / duration
            out.update(
                rms_delta_s=math.sqrt(self._u2dt / duration),
                max_abs_delta_s=self._max_u,
                rms_delta_s_rate=math.sqrt(self._rate2dt / duration),
                max_abs_delta_s_rate=self._max_rate,
                total_variation_delta_s=self._variation,
                fraction_saturated_delta_s=fraction,
            )
        if self._costs:
            out.update(
                cost_average=(self._state + self._input) / duration,
                cost_average_state=self._state / duration,
                cost_average_input=self._input / duration,
            )
            if self._alpha is not None:
                out["cost_weighted"] = 0.5 * self._weighted_state + 0.5 * self._weighted_input
        return out

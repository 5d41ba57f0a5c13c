"""FMUs the way other exporters write them, built at test time with PythonFMU (FMI 2.0) and PythonFMU3.

Each model is a few lines of Python that stand for a behaviour seen in FMUs from other tools: a
strict stop-time check (20-sim), a solver that uses the tolerance it is given (OpenModelica),
an input with a start value that must not be overwritten with 0, Integer and Boolean ports
(the FMI standard's reference FMUs), an instantiation that fails for a reason only the FMU
knows, an FMU that reports errors with messages. Nothing here is committed as a binary: the
session fixtures of conftest.py build them into a temporary folder.
"""

from __future__ import annotations

import sys
import tempfile
import textwrap
from pathlib import Path

# ------------------------------------------------------------------ FMI 2.0 (pythonfmu)

STRICT_STOP = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status


class StrictStop(Fmi2Slave):
    """y' = 1, and like 20-sim it refuses any step that ends after the declared stop time."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.stop = None
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.stop = stop_time

    def do_step(self, current_time, step_size):
        end = current_time + step_size
        if self.stop is not None and end > self.stop:
            self.log(f"StrictStop: the step to t = {end!r} ends after the stop time {self.stop!r}", status=Fmi2Status.error)
            return False
        self.y += step_size
        return True
'''

TOLERANCE = '''
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class ToleranceProbe(Fmi2Slave):
    """Reports the tolerance the master passed in fmi2SetupExperiment (-1: none)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, tolerance=1e-7)
        self.tolerance_seen = -1.0
        self.register_variable(Real("tolerance_seen", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.tolerance_seen = -1.0 if tolerance is None else float(tolerance)

    def do_step(self, current_time, step_size):
        return True
'''

INPUT_START = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status


class Reciprocal(Fmi2Slave):
    """y = 1 / u with the input's start value u = 2: a master that forces u to 0 breaks it."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 2.0
        self.y = 0.5
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def do_step(self, current_time, step_size):
        if self.u == 0.0:
            self.log("Reciprocal: u = 0, y = 1 / u is undefined", status=Fmi2Status.error)
            return False
        self.y = 1.0 / self.u
        return True
'''

DISCRETE_PORTS = '''
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class Counter(Fmi2Slave):
    """Integer and Boolean ports, as the reference FMUs Stair and Resource have them.

    count (Integer output) counts the steps plus the Integer input `extra`; even (Boolean output)
    says whether count is even; `enable` (Boolean input) stops the counting when false; level
    (Real output) = count / 2.
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.count = 0
        self.even = True
        self.extra = 0
        self.enable = True
        self.level = 0.0
        self.register_variable(Integer("count", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("even", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Real("level", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))
        self.register_variable(Integer("extra", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("enable", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete))

    def do_step(self, current_time, step_size):
        if self.enable:
            self.count += 1 + self.extra
        self.even = self.count % 2 == 0
        self.level = self.count / 2.0
        return True
'''

BROKEN_IMPORT = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class NeedsPint(Fmi2Slave):
    """Fails when instantiated, as an exported FMU whose Python dependency is missing."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))
        import a_module_this_machine_does_not_have  # noqa: F401

    def do_step(self, current_time, step_size):
        return True
'''

FAILING_STEP = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status


class FailsAt(Fmi2Slave):
    """y' = 1 until t = fail_at, where its doStep returns fmi2Error with a message of its own."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.fail_at = 0.05
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_at - 1e-12:
            self.log(f"FailsAt: the valve jammed at t = {current_time:.2f}", status=Fmi2Status.error)
            return False
        self.y += step_size
        return True
'''

SET_ONCE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class SetOnce(Fmi2Slave):
    """An input whose start value is consumed at initialisation and that refuses to be set
    afterwards (as crane-fmu's MobileCrane answers fmi2Fatal): y' = charge, charge = 2 by default.
    `sets` counts the attempts to set charge during the run."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._charge = 2.0
        self.y = 0.0
        self.sets = 0
        self.running = False
        self.register_variable(
            Real("charge", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous, getter=lambda: self._charge, setter=self._set)
        )
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))
        self.register_variable(Integer("sets", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

    def _set(self, value):
        if self.running:
            self.sets += 1
            raise RuntimeError("SetOnce: charge is consumed at initialisation and cannot be set during the run")
        self._charge = value

    def exit_initialization_mode(self):
        self.running = True

    def do_step(self, current_time, step_size):
        self.y += self._charge * step_size
        return True
'''

CALL_LOG = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class CallLog(Fmi2Slave):
    """y' = u, and the FMI calls the master made, as outputs read with the others: how many
    fmi2GetReal (this one included), fmi2SetReal and fmi2DoStep calls there were, and which call
    came just before this read (1 get, 2 set, 3 step; 0 none)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.gets = 0.0
        self.sets = 0.0
        self.steps = 0.0
        self.before = 0.0
        self._last = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        for name in ("y", "gets", "sets", "steps", "before"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def get_real(self, vrs):
        self.gets += 1
        self.before, self._last = self._last, 1.0
        return super().get_real(vrs)

    def set_real(self, vrs, values):
        super().set_real(vrs, values)
        self.sets += 1
        self._last = 2.0

    def do_step(self, current_time, step_size):
        self.y += self.u * step_size
        self.steps += 1
        self._last = 3.0
        return True
'''

# ------------------------------------------------------------------ FMI 3.0 (pythonfmu3)

DISCRETE_PORTS_3 = '''
from pythonfmu3 import Boolean, Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64, Int32


class Counter3(Fmi3Slave):
    """The FMI 3.0 twin of Counter: Int32 and Boolean ports, a Float64 output, a start value on the input."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.count = 0
        self.even = True
        self.extra = 0
        self.enable = True
        self.level = 0.0
        self.gain = 0.5
        self.register_variable(Float64("time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous))
        self.register_variable(Int32("count", causality=Fmi3Causality.output, variability=Fmi3Variability.discrete))
        self.register_variable(Boolean("even", causality=Fmi3Causality.output, variability=Fmi3Variability.discrete))
        self.register_variable(Float64("level", causality=Fmi3Causality.output, variability=Fmi3Variability.continuous))
        self.register_variable(Int32("extra", causality=Fmi3Causality.input, variability=Fmi3Variability.discrete))
        self.register_variable(Boolean("enable", causality=Fmi3Causality.input, variability=Fmi3Variability.discrete))
        self.register_variable(Float64("gain", causality=Fmi3Causality.input, variability=Fmi3Variability.continuous))

    def do_step(self, current_time, step_size):
        if self.enable:
            self.count += 1 + self.extra
        self.even = self.count % 2 == 0
        self.level = self.count * self.gain
        self.time = current_time + step_size
        return True
'''

GEARBOX_3 = '''
from enum import Enum

import numpy as np
from pythonfmu3 import Dimension, Enumeration, Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64
from pythonfmu3.variable_types import EnumerationType
from pythonfmu3.variables import Arrayable


class ScalarEnumeration(Enumeration, Arrayable):
    """An Enumeration variable with the array interface that pythonfmu3 0.3.4's get_int64 and
    set_int64 use (its Enumeration lacks it)."""

    def __init__(self, name, **kwargs):
        Enumeration.__init__(self, name, **kwargs)
        Arrayable.__init__(self, [])


class Gear(Enum):
    low = 1
    high = 2
    reverse = 3


class Gearbox3(Fmi3Slave):
    """FMI 3.0 Enumeration ports (set and got as Int64): the input gear and the output engaged,
    which follows it one step later; speed' = gear. And a Float64 array pair y = 2 u (three
    elements each, as the Reference FMUs' StateSpace has them)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.gear = 1
        self.engaged = 1
        self.speed = 0.0
        self.u = np.array([1.0, 2.0, 3.0])
        self.y = np.zeros(3)
        gears = EnumerationType("Gear", values=Gear)
        continuous, discrete = Fmi3Variability.continuous, Fmi3Variability.discrete
        self.register_variable(Float64("time", causality=Fmi3Causality.independent, variability=continuous))
        self.register_variable(ScalarEnumeration("gear", causality=Fmi3Causality.input, variability=discrete, start=1), var_type=gears)
        self.register_variable(ScalarEnumeration("engaged", causality=Fmi3Causality.output, variability=discrete), var_type=gears)
        self.register_variable(Float64("speed", causality=Fmi3Causality.output, variability=continuous))
        three = [Dimension(start="3")]
        self.register_variable(Float64("u", causality=Fmi3Causality.input, variability=continuous, dimensions=three))
        self.register_variable(Float64("y", causality=Fmi3Causality.output, variability=continuous, dimensions=three))

    def do_step(self, current_time, step_size):
        self.engaged = self.gear
        self.speed += self.gear * step_size
        self.y = 2.0 * self.u
        self.time = current_time + step_size
        return True
'''


# ------------------------------------------------------------------ controllers of other exporters

DEPTH_PD = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class DepthPd(Fmi2Slave):
    """A depth autopilot another tool exported: stern = -(k_z depth + k_theta pitch + k_q pitch_rate),
    its own names and the pitch in degrees; computed in its step from the inputs of that step, as
    a Co-Simulation FMU does, so its output at t_k is what it computed from the inputs at t_k-1."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.depth = 0.0
        self.pitch_deg = 0.0
        self.pitch_rate = 0.0
        self.k_z = 2.0  # a stable law on the paper's eq. 31
        self.k_theta = -10.0
        self.k_q = -4.0
        self.stern = 0.0
        for name in ("depth", "pitch_deg", "pitch_rate"):
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        for gain in ("k_z", "k_theta", "k_q"):
            self.register_variable(Real(gain, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("stern", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def do_step(self, current_time, step_size):
        pitch = self.pitch_deg * 3.141592653589793 / 180.0
        self.stern = -(self.k_z * self.depth + self.k_theta * pitch + self.k_q * self.pitch_rate)
        return True
'''

DEPTH_PD_3 = '''
from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64


class DepthPd3(Fmi3Slave):
    """The FMI 3.0 twin of DepthPd, under the contract's own names: delta_s = -(k_z z + k_theta theta + k_q q)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.z = 0.0
        self.theta = 0.0
        self.q = 0.0
        self.k_z = 2.0  # a stable law on the paper's eq. 31
        self.k_theta = -10.0
        self.k_q = -4.0
        self.delta_s = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous))
        for name in ("z", "theta", "q"):
            self.register_variable(Float64(name, causality=Fmi3Causality.input, variability=Fmi3Variability.continuous))
        for gain in ("k_z", "k_theta", "k_q"):
            self.register_variable(Float64(gain, causality=Fmi3Causality.parameter, variability=Fmi3Variability.tunable))
        self.register_variable(Float64("delta_s", causality=Fmi3Causality.output, variability=Fmi3Variability.continuous))

    def do_step(self, current_time, step_size):
        self.delta_s = -(self.k_z * self.z + self.k_theta * self.theta + self.k_q * self.q)
        self.time = current_time + step_size
        return True
'''

MODELS_2 = {
    "StrictStop": STRICT_STOP,
    "ToleranceProbe": TOLERANCE,
    "Reciprocal": INPUT_START,
    "Counter": DISCRETE_PORTS,
    "NeedsPint": BROKEN_IMPORT,
    "FailsAt": FAILING_STEP,
    "SetOnce": SET_ONCE,
    "DepthPd": DEPTH_PD,
    "CallLog": CALL_LOG,
}
MODELS_3 = {"Counter3": DISCRETE_PORTS_3, "Gearbox3": GEARBOX_3, "DepthPd3": DEPTH_PD_3}
#: Modules that exist only while a model is built: the builder instantiates the class once, and
#: PythonFMU bundles only the script, so inside the FMU the import fails.
BUILD_ONLY_MODULES = {"NeedsPint": "a_module_this_machine_does_not_have"}
#: Units written into a model's description after the build (PythonFMU's Real takes none).
UNITS = {"DepthPd": {"depth": "m", "pitch_deg": "deg", "pitch_rate": "rad/s", "stern": "rad"}}


def build_zoo_fmu(name: str, out_dir: Path) -> Path:
    """Build one model of :data:`MODELS_2` or :data:`MODELS_3` into ``out_dir/<name>.fmu``."""
    if name in MODELS_2:
        from pythonfmu.builder import FmuBuilder

        source = MODELS_2[name]
    else:
        from pythonfmu3.builder import FmuBuilder  # type: ignore[no-redef]

        source = MODELS_3[name]
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"zoo-{name}-") as temp:
        script = Path(temp) / f"{name.lower()}_model.py"
        script.write_text(textwrap.dedent(source))
        helper = BUILD_ONLY_MODULES.get(name)
        if helper:
            (Path(temp) / f"{helper}.py").write_text("")
            sys.path.insert(0, temp)  # PythonFMU 0.6 imports a copy of the script from elsewhere
        try:
            built = Path(FmuBuilder.build_FMU(script, dest=out_dir))
        finally:
            # The builder imports the script from its directory and leaves both behind.
            sys.modules.pop(script.stem, None)
            if helper:
                sys.modules.pop(helper, None)
            while temp in sys.path:
                sys.path.remove(temp)
    target = out_dir / f"{name}.fmu"
    if built != target:
        built.replace(target)
    if name in UNITS:
        from foreign_vehicle import write_units

        write_units(target, UNITS[name])
    return target

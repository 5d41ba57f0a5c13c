"""FMUs: locating them, driving them, building ours, and looking into anyone's.

- :mod:`cosim.fmu.ref`: an FMU's identity (path, sha256, model description), located once;
- :mod:`cosim.fmu.slave`: one FMU instance as a co-simulation component over FMPy;
- :mod:`cosim.fmu.build`: the FMUs of ``fmus/`` built from their C sources;
- :mod:`cosim.fmu.inspect`: what an FMU offers, for writing a ``plant.map``;
- :mod:`cosim.fmu.linearize`: a plant FMU's A, B by finite differences (step sizes in
  :mod:`cosim.fmu.differences`).
"""

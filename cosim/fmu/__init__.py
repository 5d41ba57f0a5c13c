"""FMUs: locating them, driving them and building ours.

- :mod:`cosim.fmu.ref`: an FMU's identity (path, sha256, model description), located once;
- :mod:`cosim.fmu.slave`: one FMU instance as a co-simulation component over FMPy;
- :mod:`cosim.fmu.build`: the FMUs of ``fmus/`` built from their C sources.

What a plant FMU offers and its linear model are the plant's business: :mod:`cosim.plant.inspect`
and :mod:`cosim.plant.linearize`.
"""

"""The vehicle behind the plant contract (``docs/contract.md``), whatever FMU carries it.

- :mod:`cosim.plant.mapping`: the contract mapped onto an FMU's own variables (``plant.map``);
- :mod:`cosim.plant.inspect`: what an FMU offers, and a suggested ``plant.map``;
- :mod:`cosim.plant.linearize`: a plant FMU's A, B by finite differences (step sizes in
  :mod:`cosim.plant.differences`);
- :mod:`cosim.plant.coefficients`, :mod:`cosim.plant.design_models`: hydrodynamic coefficients
  and the linear design models built from them.
"""

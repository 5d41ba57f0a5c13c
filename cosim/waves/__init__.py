"""Waves: spectra, the exosystem that generates them, and how they push on the plant.

- :mod:`cosim.waves.spectra`: Pierson-Moskowitz and JONSWAP spectra and their discretisation;
- :mod:`cosim.waves.exosystem`: xi' = G xi, F = H xi, depth attenuation and encounter frequency;
- :mod:`cosim.waves.forces`: the channel gains (constant, or the long-wave heave force);
- :mod:`cosim.waves.sea_state`: a scenario's ``spectrum`` mapping to (G, H, xi0).
"""

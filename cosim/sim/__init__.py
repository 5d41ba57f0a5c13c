"""Running: the generic master, the AUV closed loop built on it, and the result files it writes.

- :mod:`cosim.sim.master`: components, connections and the fixed-step loop; knows no AUV;
- :mod:`cosim.sim.gain`: a static matrix gain block;
- :mod:`cosim.sim.prepare`: a scenario designed and its FMUs located, ready to run;
- :mod:`cosim.sim.closed_loop`: a prepared scenario as plant, waves, observer and controller, run;
- :mod:`cosim.sim.metadata`: what a result's JSON records;
- :mod:`cosim.sim.result_files`: the result format, written and read.
"""

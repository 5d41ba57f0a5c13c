"""Taking the loop elsewhere: the designed controller as an FMU, the closed loop as an SSP 1.0
(System Structure and Parameterization) system, and any standard system of Co-Simulation FMUs in
the workbench's master (``docs/ssp.md``).

:mod:`~cosim.ssp.controller_fmu` builds a scenario's controller and observer as an FMI 2.0
Co-Simulation FMU (the ``DepthController`` model of ``fmus/``).

One module per job: :mod:`~cosim.ssp.schema` (namespaces and validation against the SSP 1.0 XML
schemas), :mod:`~cosim.ssp.model` (a system structure in typed form), :mod:`~cosim.ssp.reading`
(an ``.ssp`` archive or ``.ssd`` file into that form, checked against its FMUs),
:mod:`~cosim.ssp.writing` (that form into an SSD and an archive), :mod:`~cosim.ssp.export` (a
scenario into an archive: plant, waves and the controller FMU) and :mod:`~cosim.ssp.running` (a
system through :class:`cosim.sim.master.Master`).
"""

__all__ = ["SSP_SUFFIXES"]

#: The files that are SSP systems rather than scenarios: an archive and a bare System Structure
#: Description. Here, not in :mod:`~cosim.ssp.reading`, so that a command can tell without
#: loading the SSP reader.
SSP_SUFFIXES = (".ssp", ".ssd")

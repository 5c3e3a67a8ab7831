"""Export of a finished run (``run_export``): the learned controller as FMI 2
and 3 FMUs built by ``fmu_build``, with SSP and OSP system files.

The only package that loads the FMU builder; import ``pyilc.export.run_export``
when you need it (this package imports nothing)."""

"""fmu_build: turns a typed model description plus C physics into native
FMI 2.0 and FMI 3.0 Co-Simulation FMUs."""

__version__ = "0.1.0"

"""The plant: the only package that knows FMI. ``fmu`` steps any
Co-Simulation FMU through trials with fmpy (``FmuPlant``, ``PlantOptions``,
``Trial``), checked before anything is loaded; ``compiled`` is the trial
loop in C it runs when it can. It knows nothing of learning."""

from .fmu import FmuPlant, Trial, VariableFacts, read_fmu_description, variable_facts
from .options import PlantOptions

__all__ = ["FmuPlant", "PlantOptions", "Trial", "VariableFacts", "read_fmu_description", "variable_facts"]

"""The plant: the only package that knows FMI. ``fmu`` steps any
Co-Simulation FMU through trials with fmpy (``FmuPlant``, ``PlantOptions``,
``Trial``): ``description`` reads and checks the FMU before anything is
loaded, ``fmi`` is its calls for its FMI version, ``compiled`` the trial
loop in C it runs when it can and ``python_loop`` the one it runs
otherwise. It knows nothing of learning."""

from .description import VariableFacts, read_fmu_description, variable_facts
from .fmu import FmuPlant
from .options import PlantOptions
from .trial import Trial

__all__ = ["FmuPlant", "PlantOptions", "Trial", "VariableFacts", "read_fmu_description", "variable_facts"]

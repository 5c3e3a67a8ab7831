"""The lifted model of a plant: pulse responses identified from the FMU
about an operating point (``lifted.identify``, ``LiftedPlant``), the trials
they predict (``LiftedTrials``) and the plant experiments gradient ILC runs
(``PlantExperiments``)."""

from .lifted import LiftedPlant, LiftedTrials, PlantExperiments, identify

__all__ = ["LiftedPlant", "LiftedTrials", "PlantExperiments", "identify"]

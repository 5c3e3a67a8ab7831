"""The learning laws, on plain numpy arrays (nothing here knows FMI): the
base class and what a law sees of a trial (``base``), the PD family of the
paper (``pd``), norm-optimal ILC (``norm_optimal``), gradient ILC
(``gradient``), the state-space realisation norm-optimal ILC runs on
(``realization``) and the registry every command reads (``registry``).

A new law is a module of its own here and one ``registry.register`` call.
"""

from .base import Factors, LearningLaw, TrialData, apply_gain
from .gradient import GRADIENT_LAW_NAMES, GradientLaw, LinearExperiments, PulseModel
from .norm_optimal import DENSE_LIMIT, NORM_OPTIMAL_SOLVERS, REALISATION_LIMIT, NormOptimalLaw, toeplitz_gram
from .pd import ANGLE_REALISATIONS, PD_LAW_GAINS, PDGains, PDLaw, make_pd_law

__all__ = ["ANGLE_REALISATIONS", "DENSE_LIMIT", "Factors", "GRADIENT_LAW_NAMES", "GradientLaw", "LearningLaw",
           "LinearExperiments", "NORM_OPTIMAL_SOLVERS", "NormOptimalLaw", "PDGains", "PDLaw", "PD_LAW_GAINS",
           "PulseModel", "REALISATION_LIMIT", "TrialData", "apply_gain", "make_pd_law", "toeplitz_gram"]

"""Analysis on the lifted model: ``analyze`` predicts a run trial by trial
and checks its convergence conditions; ``sensitivity`` repeats that over
variants of the plant.

Import the module you need (``pyilc.analysis.analyze``): this package imports
none of them."""

"""An experiment as every command sets it up: the run configuration
(``config``), the reference (``reference``), the plant, reference and law
built from it (``setup``) and the trial loop (``trials``).

Import the module you need (``pyilc.experiment.config``): this package
imports none of them, so the command line loads only what a command uses."""

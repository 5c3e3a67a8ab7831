"""What runs an experiment: a learning run into its folder (``runner``,
``rundir``), its history (``history``) and plots (``plots``), gain tuning
(``tune``) and sweeps on Dask (``sweep``).

Import the module you need (``pyilc.run.runner``): this package imports none
of them."""

"""The model: the scenario and its settings, the numerical substructure (built-in linear, matrix
files, OpenSees) and its integrators, the specimen, the reference solution, the command period.
Pure and synchronous: no clock, no I/O."""

"""The three labs' computations: models, designs, fits and predictions, without HTTP.

Lab 1 (modelling): :mod:`app.labs.identify` and :mod:`app.labs.fit`; Lab 2 (PID):
:mod:`app.labs.pid` and :mod:`app.labs.critical`; Lab 3 (state space):
:mod:`app.labs.statespace` and :mod:`app.labs.estimator`. :mod:`app.labs.compile` turns every
design into the universal controller of ``hardware.control`` and :mod:`app.labs.predict` runs it
against a plant. Conventions and the reference values the tests reproduce are in
``docs/control-reference.md``. Bad input raises :class:`app.labs.errors.LabInputError`.
"""

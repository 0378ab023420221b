"""The command lines: one module each, whose ``main(argv=None) -> int`` is the command.

=================================  ===================  ===========================
module                             console script       in a checkout
=================================  ===================  ===========================
:mod:`agents.commands.train`       ``aerobat-train``    ``python train.py``
:mod:`agents.commands.evaluate`    ``aerobat-evaluate`` ``python evaluate.py``
:mod:`agents.commands.sweep`       ``aerobat-sweep``    ``python sweep.py``
=================================  ===================  ===========================

They live in the package so that an installed wheel has them (``[project.scripts]`` of
pyproject.toml); the top-level scripts only call them.
"""

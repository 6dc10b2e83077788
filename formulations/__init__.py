"""The models of the study: vehicle, cycles, motors, battery, planetary gear, transmission limits and
the rule-based strategy as functions of arrays, plus the optimisation programs built from them.

No file reading (that is :mod:`iotools`) and no solving (that is :mod:`solvers`); SI units inside.
"""

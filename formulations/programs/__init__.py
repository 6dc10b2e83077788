"""Optimisation programs built from arrays: the study's problems stated for CasADi and CVXPY (sizing,
the eq. (26) speed split, the ratio NLP of eqs. (16)–(21), the shift-budget LP); :mod:`solvers` solves them.
"""

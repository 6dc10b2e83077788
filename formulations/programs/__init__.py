"""Optimisation programs built from arrays: the study's problems stated for CasADi and CVXPY (sizing,
the eq. (26) speed split, the ratio NLP of eqs. (16)–(21), the shift-budget LP); :mod:`solvers` solves them.
"""

# IPOPT settings every CasADi program of this package starts from (quiet, adaptive barrier); each program
# adds its own tolerances and iteration limit on top.
IPOPT_BASE = {"print_level": 0, "sb": "yes", "mu_strategy": "adaptive"}

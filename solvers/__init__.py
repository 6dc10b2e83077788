"""Numerical methods that run and solve the study's models: backward and forward simulation, full-load
performance, the eq. (26) split and its certificates, search over (k, i1, i0) (PSO, NSGA-II, grid),
dynamic programming and the relaxation bound.
"""

"""Verification as code: the Radau reference and its compiled right-hand side, convergence orders,
the co-simulation baseline and the stability study.
"""

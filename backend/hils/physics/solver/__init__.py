"""The solver: the readable and the compiled assembly, the Newmark step with its corrective force,
segment switching, sparsity and the sparse linear solve, and the named data the compiled step
receives.
"""

"""Element kinds: what an element is, the registry of kinds, the numba kernels of each kind family
and their parameter declarations (docs/physics.md, "Element kinds").
"""

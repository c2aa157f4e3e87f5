"""Pure numerics of the coupled excavator model (SINDYS method).

Imports nothing from the rest of the ``hils`` package.
"""

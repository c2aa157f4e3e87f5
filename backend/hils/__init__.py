"""HILS console for the electric swing motor of a hybrid hydraulic excavator."""

__version__ = "0.1.0"

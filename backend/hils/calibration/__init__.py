"""Calibration of a machine model to a measured log: the document (``calibration_spec``), the
residuals against the cycle's measured reference (``residuals``), the simulations on the study
engine's Dask cluster (``evaluation``), the fit and its statistics (``fit``, ``confidence``) and
the new machine version (``machine_version``)."""

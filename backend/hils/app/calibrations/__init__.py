"""Calibrations in the console: the table and its queries (``calibration_store``), the manager
running one calibration at a time on the study engine's cluster (``calibration_manager``)."""

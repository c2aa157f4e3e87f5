"""Field data: measured logs of a test machine turned into duty cycles with their measured
reference (``reference.py``), for comparing the model with measurement and calibrating it.

``log_reader`` / ``log_formats`` read MF4, CSV and Parquet logs; ``mapping`` is the document
that says which channel is which cycle column; ``resample`` puts a channel on the cycle's grid
(gaps, zero-phase anti-aliasing); ``importer`` makes the cycle and ``cycle_files`` writes it;
``machine_ranges`` holds the bounds it is checked against; ``delay`` estimates a measurement's
delay by cross-correlation."""

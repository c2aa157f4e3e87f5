"""Field data: measured logs of a test machine turned into duty cycles with their measured
reference (``reference.py``), for comparing the model with measurement and calibrating it."""

"""Recorded traces: the trace store (Arrow IPC while running, Parquet after), decimation
for plots, comparison of runs, exports (Parquet, CSV, MF4).
"""

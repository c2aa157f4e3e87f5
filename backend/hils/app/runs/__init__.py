"""Runs while they happen and after: the run manager (start, stop, e-stop, the worker
process), the run store, the trip latch, run phases and health, the virtual bench's
lifetime and the live hub that streams a run to every viewer.
"""

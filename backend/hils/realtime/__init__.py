"""Real-time worker infrastructure: periodic clock, latency histograms, shared-memory telemetry
ring, crash-safe trace recorder, safety supervisor."""

"""Studies: parameter sweeps, designs of experiments and sensitivity over a campaign, run
point by point in simulation on a Dask cluster (docs/studies.md).

Layer: above ``assessment`` and ``realtime`` (a point is a campaign run offline and judged),
below ``app`` and ``cli``.
"""

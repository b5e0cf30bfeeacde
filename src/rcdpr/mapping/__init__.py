"""Step VI (paper §3.6): the feasibility map F[n_C, n_P] and its metrics.

``engine`` computes a map in chunks of configurations (local processes or dask), ``fmap``
holds it (:class:`~rcdpr.mapping.fmap.FeasibilityMap`), ``store`` keeps maps on disk keyed by
a content hash of everything they depend on.
"""

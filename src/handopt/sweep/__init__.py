"""Family-agnostic sweeps: a config's designs × objects, evaluated in parallel, stored.

``runner.run_sweep`` is the entry point; ``sampling`` (the config's designs),
``planning`` (tasks, longest first), ``tasks`` (one task's rows), ``cost`` (the work
estimate), ``memory``, ``backends`` / ``dask_backend`` / ``worker`` (local processes
or a Dask cluster), ``store`` (the Parquet dataset, resume), ``progress``, ``selection``
(``--designs`` lists) and ``alloc`` (the workers' allocator).
"""

"""Running jobs: executors (local processes | Dask), later the benchmark run loop."""

"""Jobs: the executor layer (this process, local worker processes, a Dask cluster) and the
resumable, checksummed ledger that ``gen`` and ``run`` keep their finished units in."""

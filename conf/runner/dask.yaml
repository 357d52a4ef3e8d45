# Independent variants/objects in parallel with prefect-dask: a local cluster by default,
# `runner.address=tcp://host:8786` for an existing one.
kind: dask
workers: 2
address: null
torch_threads: 1       # per worker process: the workers share the cores

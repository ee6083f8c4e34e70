"""Monte Carlo sweeps over perturbed worlds: the trials, their folder (resumable), the executors
(process pool, Dask) and the report."""

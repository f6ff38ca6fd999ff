"""The outputs of a run, pure functions of its Trace: metrics (metrics.json), trace.parquet, the Rerun
recording and the run directory that holds them. Imports no MuJoCo."""

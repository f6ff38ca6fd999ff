"""Studies built from runs: controller comparisons, frequency-response identification, parameter sweeps and
Monte Carlo, and the report that audits the paper's claims."""

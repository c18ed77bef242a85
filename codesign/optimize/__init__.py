"""Design optimization: the CMA-ES engine, the evaluation of one design, and the run store."""

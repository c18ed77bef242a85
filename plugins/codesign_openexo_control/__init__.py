"""OpenExo's firmware controllers on simulated sensors (FSRs, encoders, gait-phase estimate)."""

"""A run's figures of merit, its plots and summary, the paper's findings, and runs of many scenarios."""

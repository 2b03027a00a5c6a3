"""A run's and a sweep's results: records, summaries, figures, tables and reports (no simulator)."""

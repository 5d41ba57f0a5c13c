"""Post-processing from result files alone: metrics, tables, plots, batch reports, sea-state figures."""

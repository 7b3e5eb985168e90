"""Reports rendered from result files: model cards and results tables."""

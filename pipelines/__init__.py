"""Pipeline recipes (TOML). See :func:`coast_vision.pipeline.list_recipes`."""

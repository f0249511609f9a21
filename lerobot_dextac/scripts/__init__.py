"""Console scripts of the DexTac plugin (see pyproject.toml [project.scripts])."""

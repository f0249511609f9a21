"""DexTac dataset helpers: features (schema), dataset card, integrity checks, the 0.5 deg sample filter."""

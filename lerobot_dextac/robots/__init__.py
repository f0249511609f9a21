"""Robots of the DexTac plugin."""

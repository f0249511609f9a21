"""Teleoperators of the DexTac plugin."""

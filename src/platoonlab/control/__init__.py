"""Cooperative controllers: one module per family."""

"""Example components registered from outside platoonlab (docs/extending.md)."""

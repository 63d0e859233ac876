"""Optional bridges to external systems (never imported by the core)."""

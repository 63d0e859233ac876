"""Running scenarios and writing run folders."""

"""role_engine."""

"""ai_core."""

"""omni_vision."""

"""omni_control."""

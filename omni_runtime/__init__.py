"""omni_runtime."""

"""omni_camera."""

"""omni_bringup."""

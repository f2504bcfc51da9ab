"""omni_localization."""

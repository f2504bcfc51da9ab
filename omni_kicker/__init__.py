"""omni_kicker."""

"""omni_kinematics."""

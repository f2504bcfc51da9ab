"""motor_board."""

# How the current motion goal is going. control -> role_engine, on change and at 10 Hz.

uint8 IDLE = 0
uint8 MOVING = 1
uint8 REACHED = 2
uint8 BLOCKED = 3
uint8 FAULT = 4   # bad input (non-finite pose or goal): voltages zeroed

# stamp: the pose tick this status was computed on; frame_id: field.
std_msgs/Header header
# The goal this status is about [-].
uint32 goal_id
# Status [enum].
uint8 status
# Distance from the reference point to the goal's end [m].
float64 distance_to_goal
# Heading error to the reference heading, wrapped to [-pi, pi) [rad].
float64 heading_error
# Current reference point, field frame [m, rad].
Waypoint reference
# Human-readable reason for FAULT or BLOCKED; empty otherwise.
string message

# One robot's role.

# Robot name, "r1".."r4".
string robot
# Assigned role.
Role role
# Its parameters.
RoleParameters parameters

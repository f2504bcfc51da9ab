# One message crossing the team radio, authenticated (team_link; issue 9, in the spirit of
# MAVLink 2 message signing). team_link <-> team_link, radio domain only.

# Topic of the carried message on the sender's localhost, e.g. "/cyan/r1/local_world".
string topic
# ROS type of the carried message, e.g. "omni_msgs/msg/LocalWorld".
string type_name
# Who signed it: "<team>/<robot>" for a robot, "<team>/ground" for the ground station.
string sender
# First 8 bytes of SHA-256 of the team key, big-endian (names the key, reveals nothing) [-].
uint64 key_id
# Increases with every envelope of a sender: max(last + 1, wall clock in microseconds) [-].
uint64 sequence
# The carried message, CDR-serialized (rclpy.serialization).
uint8[] payload
# HMAC-SHA256 under the team key over the fields above (team_link.core.signed_bytes), 32 bytes.
uint8[] tag

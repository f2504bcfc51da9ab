"""Signed team links over the radio: envelopes, keys, the team-link node (issue 9)."""

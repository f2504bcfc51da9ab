# What one process's endpoints are matched with (omni_runtime.matching). Hidden topic
# /_graph/matches, transient local, sent when it changes. A simulator in lockstep starts the
# match only once every process's endpoints are matched with every peer its own view of the
# graph shows, so no process misses the first messages of another (sim_bridge.bridge).

# The process: "<hostname>/<pid>".
string source
# Its nodes, made.
string[] nodes
# Its nodes not settled yet: still being made, or (a recorder) still deciding what to take how.
string[] pending
# One entry per endpoint of its nodes (hidden topics left out): the topic,
string[] topics
# true for a publisher (matched: subscriptions), false for a subscription (matched: publishers),
bool[] publisher
# and the peers it is matched with, its own process's (intra-process delivery) included.
uint32[] matched

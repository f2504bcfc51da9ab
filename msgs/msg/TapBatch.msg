# Messages the nodes of one process published, CDR-serialized as they went out, gathered for the
# recorder (omni_runtime.tap): one DDS message carries many. Hidden topic /_tap/batch, volatile;
# the same type says on /_tap/endpoints which publishers the process's tap serves.

# The process: "<hostname>/<pid>/<participant>", participant: its DDS GUID prefix in hex [-].
string source
# Counts this source's batches from 1 [-].
uint32 seq
# CPU time the process's spinning thread has spent in its tap so far: its flushes, which
# serialize what was kept and send the batches (the append of each message as it is published is
# not counted, nor what Fast DDS's own threads do) [ns].
uint64 cpu_ns
# On /_tap/endpoints (latched; no messages then): every publisher of the process a recorder may
# ask to tap, "<topic> <node>" (node: fully qualified name), one entry per publisher; the full
# list, sent whenever it changes.
string[] endpoints
# There too: the process's nodes whose publishers are all in endpoints (made) ...
string[] nodes
# ... and the nodes still being made (their publishers may yet come).
string[] pending
# One element per tapped message, in the order they were published:
# topic of the message.
string[] topics
# Wall clock (system time) when it was published, ns since the epoch.
int64[] log_times
# The publisher's count of its messages, from 1 (the MCAP sequence) [-].
uint32[] sequences
# Length of the message's bytes in data [-].
uint32[] sizes
# The messages' CDR bytes, one after the other.
uint8[] data

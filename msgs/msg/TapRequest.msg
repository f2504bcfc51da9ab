# The topics a recorder takes from the processes' taps instead of subscribing to them
# (omni_runtime.tap, omni_bringup.recorder). Hidden topic /_tap/request, transient local, sent
# when it changes and once a second; a request not renewed for 3 s is dropped.

# The recorder: "<hostname>/<pid>/<node>" [-].
string recorder
# Topics to tap, exact names.
string[] topics

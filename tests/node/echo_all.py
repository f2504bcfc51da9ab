"""A process that echoes every omni_msgs type (and tf2_msgs/TFMessage): /roundtrip/X -> .../echo."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from omni_runtime import qos
from omni_runtime.messages import message_types
from omni_runtime.node import OmniNode
from omni_runtime.process import NodeSpec, run_nodes


class Echo(OmniNode):
    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        self._keep = []
        for cls in [*message_types("omni_msgs"), *message_types("tf2_msgs")]:
            pub = self.create_publisher(cls, f"/roundtrip/{cls.__name__}/echo", qos.COMMAND)
            self._keep.append(self.create_subscription(
                cls, f"/roundtrip/{cls.__name__}", pub.publish, qos.COMMAND))


if __name__ == "__main__":
    sys.exit(run_nodes([NodeSpec("__main__:Echo", "echo")]))

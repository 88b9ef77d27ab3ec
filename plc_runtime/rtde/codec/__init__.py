"""The RTDE wire protocol, sans-IO: framing, recipes, the server's and the client's sessions.

No module here touches a socket: bytes in, events out; events in, bytes out. ``server.py`` and
``client.py`` one level up own the asyncio transports, ``memory.py`` the in-memory link.
"""

from plc_runtime.rtde.codec.client import *  # noqa: F403
from plc_runtime.rtde.codec.framing import *  # noqa: F403
from plc_runtime.rtde.codec.recipes import *  # noqa: F403
from plc_runtime.rtde.codec.server import *  # noqa: F403

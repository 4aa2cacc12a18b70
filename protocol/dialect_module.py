"""The generated dialect module, the one place the rest of the code imports it from.

Everything is MAVLink 2: the module is generated for wire protocol 2.0, so
no environment variable (pymavlink's ``MAVLINK20``) can change what we speak.
"""

from __future__ import annotations

from protocol.generated import puma_search as mavlink

MAVLinkMessage = mavlink.MAVLink_message

__all__ = ["MAVLinkMessage", "mavlink"]

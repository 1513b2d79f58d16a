"""trav's Fast DDS profile: a 16 MiB shared-memory segment, so large frames are not lost.

    python -m trav.ros.fastdds        # prints the profile's path (for a driver's environment)

Fast DDS (ROS 2 Jazzy's default middleware) sends between processes on one machine through
shared memory, one segment per publishing process, 512 KiB by default. A message that does not
fit beside the unread ones overwrites them, so a best-effort subscriber (the node's inputs,
sensor-data QoS) silently loses messages once a frame's messages exceed the segment: an image
and a cloud published back to back, or one image above 512 KB. :func:`apply_profile` points
Fast DDS at :data:`PROFILE` (``fastdds_profile.xml``, next to this file) before the process
starts its participant, unless the user chose a profile of their own. ``trav.ros.node`` and
``trav.ros.play`` call it; docs/ros2.md ("Lost messages") has the measurements.

``TRAV_ROS_FASTDDS_PROFILE``: unset or empty: the shipped profile; ``0`` / ``off`` / ``false``
/ ``no``: none (Fast DDS's defaults); a path: that XML file instead.
"""

from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping
from pathlib import Path

from trav.errors import ConfigError

PROFILE = Path(__file__).resolve().with_name("fastdds_profile.xml")
#: the variables Fast DDS reads its profile file from: 2.x (Jazzy) and 3.x (Kilted on)
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
SWITCH = "TRAV_ROS_FASTDDS_PROFILE"
OFF = ("0", "off", "false", "no")


def apply_profile(environ: MutableMapping[str, str] | None = None, cwd: Path | None = None) -> str:
    """Set the profile variables in ``environ`` (default ``os.environ``, before ``rclpy.init``)
    to trav's profile, or to ``TRAV_ROS_FASTDDS_PROFILE``'s file, unless it is off, the user
    set a profile (either variable, ``SKIP_DEFAULT_XML``, a ``DEFAULT_FASTRTPS_PROFILES.xml`` in
    ``cwd``) or the middleware is not Fast DDS. Returns what was done, one line (for the log).
    Raises :class:`ConfigError` when ``TRAV_ROS_FASTDDS_PROFILE`` names a missing file."""
    env = os.environ if environ is None else environ
    choice = env.get(SWITCH, "").strip()
    if choice.lower() in OFF:
        return f"Fast DDS profile: none of trav's ({SWITCH}={choice})"
    rmw = env.get("RMW_IMPLEMENTATION", "")
    if rmw and not rmw.startswith("rmw_fastrtps"):
        return f"Fast DDS profile: not set (RMW_IMPLEMENTATION={rmw})"
    own = [k for k in PROFILE_VARS if env.get(k)]
    if own:
        return f"Fast DDS profile: the user's ({own[0]}={env[own[0]]})"
    if env.get("SKIP_DEFAULT_XML", "") == "1":
        return "Fast DDS profile: none (SKIP_DEFAULT_XML=1)"
    local = (cwd or Path.cwd()) / "DEFAULT_FASTRTPS_PROFILES.xml"
    if local.is_file():
        return f"Fast DDS profile: the user's ({local})"
    path = Path(choice).expanduser() if choice else PROFILE
    if not path.is_file():
        raise ConfigError(f"{SWITCH}={choice}: no such Fast DDS profile file (unset it for trav's, 0 for none)")
    for k in PROFILE_VARS:
        env[k] = str(path)
    return f"Fast DDS profile: {path}" + ("" if choice else " (16 MiB shared-memory segment; "
                                           f"{SWITCH}=0 turns it off)")


if __name__ == "__main__":
    print(PROFILE)
    sys.exit(0)

<?xml version="1.0" encoding="UTF-8" ?>
<!--
  trav's Fast DDS profile (docs/ros2.md, "Lost messages"): the shared-memory transport with a
  16 MiB segment instead of Fast DDS's 512 KiB, plus UDPv4 as Fast DDS has by default.

  A publishing process writes every message it sends to another process on this machine into
  its own segment; when a message does not fit beside those not yet read, Fast DDS overwrites
  the unread ones, and a best-effort reader silently loses them. One frame of the default
  synthetic world (a 184 KB image and a ~330 KB cloud, published back to back) already fills
  512 KiB. trav.ros.node and trav.ros.play load this file unless FASTRTPS_DEFAULT_PROFILES_FILE
  (FASTDDS_DEFAULT_PROFILES_FILE) is set or TRAV_ROS_FASTDDS_PROFILE=0; for a camera or LiDAR
  driver, export FASTRTPS_DEFAULT_PROFILES_FILE=$(python -m trav.ros.fastdds) before it starts.
  The segment lives in /dev/shm (pages used only as they are written); make it bigger for
  larger frames (a copy of this file, TRAV_ROS_FASTDDS_PROFILE=/path/to/the/copy.xml).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>trav_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>trav_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="trav_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>trav_shm</transport_id>
        <transport_id>trav_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>

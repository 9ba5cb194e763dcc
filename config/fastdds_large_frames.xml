<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for best-effort delivery of large radar frames (radar_diffusion_ros).

  A ColoRadar RadarCubeMsg is 786 KB. With Fast DDS's default transports it does not fit the
  shared-memory segment, falls back to fragmented UDP, and best-effort samples are lost (in whole
  or in part) whenever one fragment is. This profile gives both transports room for whole frames:
  a 16 MB shared-memory segment (same host) and 16 MB UDP socket buffers (other hosts).

  Use it in EVERY process that publishes or subscribes the frames:
    export FASTRTPS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix radar_diffusion_ros)/share/radar_diffusion_ros/config/fastdds_large_frames.xml
  and set the node's qos_reliability to best_effort to match a best-effort publisher.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_large</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
      <maxMessageSize>4194304</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp_large</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>16777216</sendBufferSize>
      <receiveBufferSize>16777216</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="radar_large_frames" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_large</transport_id>
        <transport_id>udp_large</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>

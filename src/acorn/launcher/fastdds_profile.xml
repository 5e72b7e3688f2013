<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the ACT-ACORN stack (loaded through FASTRTPS_DEFAULT_PROFILES_FILE).
     Shared memory with a segment that holds many 480x640 rgb8 frames (921,600 B each; the default
     512 KiB segment holds none, so frames fell back to fragmented UDP and were lost), plus UDPv4 on
     the loopback interface only, with large socket buffers, for discovery and anything else. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>acorn_shm</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
      <port_queue_capacity>512</port_queue_capacity>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>acorn_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="acorn_participant" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>acorn_shm</transport_id>
        <transport_id>acorn_udp_loopback</transport_id>
      </userTransports>
    </rtps>
  </participant>
</profiles>

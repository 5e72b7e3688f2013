<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for a stack split over hosts (docs/USING_ROS.md, "Across hosts"): UDPv4 on every
     interface, no shared memory (which only reaches processes of one machine, and would carry the
     traffic of two network namespaces of one machine around their link). Load it with
     FASTRTPS_DEFAULT_PROFILES_FILE on every host, with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
     (multicast discovery on the local network) or ROS_STATIC_PEERS=<the other hosts' addresses>
     (unicast, where multicast does not pass). The stack's default profile (fastdds_profile.xml)
     talks over loopback only: nothing leaves the machine. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>acorn_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="acorn_hosts" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>acorn_udp</transport_id>
      </userTransports>
    </rtps>
  </participant>
</profiles>

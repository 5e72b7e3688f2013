<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the ACT-ACORN stack (loaded through FASTRTPS_DEFAULT_PROFILES_FILE).
     Shared memory with a segment that holds many 480x640 rgb8 frames (921,600 B each; the default
     512 KiB segment holds none, so frames fell back to fragmented UDP and were lost), plus UDPv4 on
     the loopback interface only, with large socket buffers, for discovery and anything else.
     A shared-memory port that is full drops what is pushed to it; a reliable sample is then sent
     again once its writer's heartbeat asks the reader what it lacks. Fast DDS beats every 3 s,
     longer than the monitor waits for an ended episode's last messages (close_grace, 0.5 s). With
     a port of 16 or 4 messages, 8 of 18 short composed runs made a bag that lost its last steps;
     with a beat every 100 ms none of 5 runs (25 episodes) did (tests/ros/test_shm_repair.py). A
     2-worker sweep's bag that lost its last 43 steps with the port of 512 was, we guess, the same.
     The port holds 4096 messages (512: 57 steps of the nine messages a step sends the monitor). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>acorn_shm</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
      <port_queue_capacity>4096</port_queue_capacity>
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
  <data_writer profile_name="acorn_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

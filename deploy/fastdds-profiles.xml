<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profiles for ROS 2 nodes and other Fast DDS programs that talk to himmd, the
     settings himmd configures in code (docs/operations.md). Use with
     FASTRTPS_DEFAULT_PROFILES_FILE=this-file.

     Default: UDPv4 with 4 MiB buffers, which image-sized samples need; no shared memory:
     Fast DDS 2.9's shared-memory ports do not survive a process killed mid-transfer
     (docs/robustness.md). Reliable writers send a heartbeat every 100 ms while samples are
     unacknowledged (dds.heartbeat_period_ms), not every 3 s, so a lost last fragment is
     asked for again within 0.1 s.

     Lossy, rate-limited links over UDP (docs/operations.md, "Slow and lossy links"): the
     profiles named *_lossy_link are himmd's dds.udp_max_message_bytes: 1400 and
     dds.max_bytes_per_second: 1000000. Each DDS fragment then fits one IP packet of a
     1500-byte MTU, so a lost packet costs one fragment to repair instead of a whole 64 KB
     datagram, and writers send at most 1 MB/s in 10 ms slices (8 Mbit/s: set it below the
     narrowest link) instead of bursts the link's queue drops. Fast DDS 2.9 reads a flow
     controller from XML only as the participant's throughputController, which applies to
     ASYNCHRONOUS writers: select the writer profile too (ROS 2: set
     RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS, or name the profile per topic). TCP
     (dds.transport: tcp) needs none of this: it retransmits and paces itself. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>himm_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>himm_udp_lossy_link</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
      <maxMessageSize>1400</maxMessageSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="himm_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>himm_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <participant profile_name="himm_participant_lossy_link">
    <rtps>
      <userTransports>
        <transport_id>himm_udp_lossy_link</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <throughputController>
        <bytesPerPeriod>10000</bytesPerPeriod>
        <periodMillisecs>10</periodMillisecs>
      </throughputController>
    </rtps>
  </participant>
  <data_writer profile_name="himm_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
  <data_writer profile_name="himm_writer_lossy_link">
    <qos>
      <publishMode>
        <kind>ASYNCHRONOUS</kind>
      </publishMode>
    </qos>
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

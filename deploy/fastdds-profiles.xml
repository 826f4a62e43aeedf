<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile for ROS 2 nodes and other Fast DDS programs that talk to himmd:
     the transport himmd configures in code by default, UDPv4 with 4 MiB buffers, which
     image-sized samples need. No shared memory: Fast DDS 2.9's shared-memory ports do not
     survive a process killed mid-transfer (docs/robustness.md). Use with
     FASTRTPS_DEFAULT_PROFILES_FILE=this-file. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>himm_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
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
</profiles>

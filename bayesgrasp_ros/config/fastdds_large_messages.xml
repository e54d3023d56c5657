<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile for the bayesgrasp cell (rmw_fastrtps_cpp), used by default through
  FASTRTPS_DEFAULT_PROFILES_FILE (ros2_ws/setup_env.bash, docker/Dockerfile).

  Why: a 640x480 32FC1 depth image is 1.2 MB, above Fast DDS's default shared-memory segment (512 kB), so with the
  built-in transports it travels as UDP fragments, and a best-effort sample with one lost fragment is lost. Measured
  here (2 subscriber processes, 50 images at 5 Hz, sensor-data QoS): built-in transports 6 and 7 of 50 received; this
  profile 50 and 50. Shared memory with 16 MB segments carries the images on one host; the UDP buffers help between
  hosts (the kernel caps them at net.core.rmem_max / wmem_max: raise those on a real multi-host cell).
  Your own file wins: set FASTRTPS_DEFAULT_PROFILES_FILE before sourcing the environment.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>bayesgrasp_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
      <maxMessageSize>4194304</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>bayesgrasp_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>8388608</sendBufferSize>
      <receiveBufferSize>8388608</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="bayesgrasp_large_messages" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>bayesgrasp_shm</transport_id>
        <transport_id>bayesgrasp_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>

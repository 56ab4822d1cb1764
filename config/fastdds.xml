<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of every teg_ros process (nodes, recorder, launcher). teg_ros points
  FASTRTPS_DEFAULT_PROFILES_FILE at this file unless that variable is already set (then
  the user's own profile is used, and the limits below are the user's to keep).

  Why: the graph keeps up to `window` steps in flight (docs/graph.md, Speed). With a
  window of 2048 the player hands Fast DDS up to 2 x 2048 samples at once, and a
  subscriber of every topic (the recorder) can have ~10 topics x the window queued in its
  shared-memory (SHM) port. Fast DDS's defaults (segment 512 KiB, port queue 512
  descriptors; Fast DDS 2.14 docs, "Shared Memory Transport", SharedMemTransportDescriptor)
  overflowed under load: the samples were dropped at the port and recovered only at the
  writer's next heartbeat (3 s by default), after a short run's recorder had closed its bag.

  Values (engineering choices, not physics):
  - port_queue_capacity 8192 descriptors (16 x the default): twice the player's
    2 x 2048 start burst. A port holds only what the reader's Fast DDS receive thread has
    not yet moved into the reader's history, so it fills only while that thread is
    starved of CPU. ~20 bytes each: 0.2 MB per port file in /dev/shm.
  - segment_size 1 MiB per participant (2 x the default): a sample takes ~100-200 bytes
    of its writer's segment until every reader has taken it, so the player's 2 x 2048
    samples fit. The segment is allocated in full in /dev/shm (measured: 1.1 MB per
    participant, beside a default 0.54 MB one that Fast DDS adds under LOCALHOST
    discovery), so a graph of 9 participants takes ~20 MB: two graphs side by side
    (pytest -n 2) stay inside Docker's default 64 MB /dev/shm.
  - UDPv4 as well as SHM: the default transports, which discovery and a by-hand node
    without this profile rely on (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST restricts
    discovery to this host; it does not touch the transports).
  - heartbeatPeriod 100 ms (default 3 s): a sample lost anyway is repaired in a tenth of a
    second, well inside the recorder's clock_grace_s. Fast DDS sends periodic heartbeats
    only while a writer has unacknowledged samples, so an idle graph sends none.
  - publishMode ASYNCHRONOUS (rmw_fastrtps's own default is synchronous): a write only
    queues the sample, and the writer's Fast DDS thread sends what has queued. A node
    publishes the steps of a wake-up in a burst; sent synchronously, each sample was
    pushed to each reader's SHM port on its own, waking that reader's receive thread
    once per sample. Measured on the graph (WLTC, 20 Hz, 4 s mid-run, perf stat of all 8
    processes, 2 pairs): context switches per step and process 2.1-4.2 -> 0.5-1.6, CPU per
    step 1,059 -> 930 and 720 -> 671 us, steps done in the same 4 s +9 to +15 %. teg_ros
    sets RMW_FASTRTPS_PUBLICATION_MODE=AUTO beside this file (teg_ros.ros.ros_env), which
    tells rmw_fastrtps to take the mode from here; a user's own value of it wins.
  rmw_fastrtps (Jazzy) loads this file's default profiles, creates its participant from the
  default participant profile, and starts each writer from the default data-writer QoS,
  setting the ROS QoS of the topic (history, depth, reliability, durability) over it
  (rmw_fastrtps_shared_cpp participant.cpp / publisher creation; read there, not measured
  for the heartbeat). The SHM sizes are measured: tests/test_fastdds_profile.py.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>teg_ros_shm</transport_id>
        <type>SHM</type>
        <segment_size>1048576</segment_size>
        <port_queue_capacity>8192</port_queue_capacity>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>teg_ros_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="teg_ros_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>teg_ros_shm</transport_id>
          <transport_id>teg_ros_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="teg_ros_writer" is_default_profile="true">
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
</dds>

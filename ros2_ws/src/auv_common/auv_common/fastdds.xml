<?xml version="1.0" encoding="UTF-8"?>
<!--
  The project's Fast DDS participant and writer defaults, loaded by every process our tools start
  (auv_common.dds.dds_defaults sets FASTRTPS_DEFAULT_PROFILES_FILE to this file unless the
  user names a file of their own). rmw_fastrtps still sets each writer's ROS QoS (reliability,
  durability, history, depth); this adds what ROS QoS cannot say.

  heartbeatPeriod: a reliable writer learns that its readers have a sample only when they answer
  a heartbeat. A writer whose history is full (a lockstep topic after 100 steps) sends one with
  every sample; any other (the clock's /lockstep/end, a node's last messages before it exits)
  only every heartbeat period, 3 s by default. Waiting for those acknowledgements
  (wait_for_all_acked, at the end of every run) then took up to 3 s per wait; at 0.1 s it is
  about a tenth of a second, and a busy lockstep writer is not affected (measured).

  leaseAnnouncement: how often a participant announces itself to those it knows, 3 s by
  default. Now and then a process that starts and one already running miss each other's first
  discovery messages (seen, not explained) and match only at the next periodic announcement:
  a planner node's first path reached a subscriber that had been waiting 1.5-2.8 s after it
  was published in 3 of 30 starts, the subscriber seeing the planner's writer just before.
  At 0.5 s the slowest of 30 starts took 1.2 s from spawn to path, and short recorded runs
  end 1-3 s sooner (auv-bench overhead). The lease itself (how long a silent participant is
  kept) stays 20 s.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="auv_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>500000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="auv_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

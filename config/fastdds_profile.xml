<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The Fast DDS participant profile of every node a run starts (omni_humanoid_tools/harness/run.py
  node_environment sets FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is set already).

  A participant announces itself 5 times, 100 ms apart, when it is created, then every 3 s.
  When two runs start at once on a 2-core machine, a node often comes up after its peers'
  announcements have ended and is seen only at the next 3 s announcement: the graph took
  3.7-4.8 s to come up instead of 0.6-1.2 s. Announcing 20 times over 2 s covers the start.

  A reliable writer repairs what a reader missed when the reader answers its heartbeat,
  sent every 3 s by default: a lockstep recorder stopped for 2 s then held the plant
  2.6 s more until the repair. Every 0.1 s here (docs/lockstep.md#nothing-lost).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="omni_humanoid_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="omni_humanoid_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

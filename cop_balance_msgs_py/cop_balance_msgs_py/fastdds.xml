<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of the cop_balance nodes (cop-balance run and the launch file point
  FASTRTPS_DEFAULT_PROFILES_FILE here unless you set your own profile).

  Participants announce themselves every 100 ms instead of Fast DDS's default 3 s. A participant
  that starts after another one is matched only once the older one announces itself again: with
  3 s, 4 of 10 publishers started next to a running subscriber waited 1.6-2.7 s for the match
  (the others 0.03 s), so a node started last (a real-time sim, a replay) streamed for seconds
  into nothing. With 100 ms every match took 0.04-0.2 s (tests/test_middleware.py measures it).
  More initial announcements did not help (the wait is for the older participant).

  Reliable writers send their periodic heartbeat every 50 ms instead of Fast DDS's default 3 s.
  A reader acknowledges on a heartbeat, so with 3 s a writer's samples stayed unacknowledged
  for up to 3 s: "all acknowledged" after a burst took 2.8 s (0.055 s with 50 ms), every 1 kHz
  writer ran with its 1000-sample history full, and the lockstep loop with recording ran about
  4 % slower (bench/bench.py). QoS (reliability, history, depth) still come from the code.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="cop_balance_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>100000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="cop_balance_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>50000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

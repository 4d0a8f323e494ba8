<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile of the cop_balance nodes (cop-balance run and the launch file point
  FASTRTPS_DEFAULT_PROFILES_FILE here unless you set your own profile).

  Reliable writers send their periodic heartbeat every 50 ms instead of Fast DDS's default 3 s.
  A reader acknowledges on a heartbeat, so with 3 s a writer's samples stayed unacknowledged
  for up to 3 s: "all acknowledged" after a burst took 2.8 s (0.055 s with 50 ms), every 1 kHz
  writer ran with its 1000-sample history full, and the lockstep loop with recording ran about
  4 % slower (bench/bench.py). QoS (reliability, history, depth) still come from the code.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="cop_balance_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>50000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the runs spread over hosts (run_formation.py --nodes): a lost packet of
     a reliable stream is resent within about 10 ms instead of Fast DDS's default 3 s
     heartbeat period. In the lockstep every step waits for its messages, so each loss would
     otherwise stall the whole run for up to 3 s. Only the reliability protocol's timing is set
     here: QoS, discovery (ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_STATIC_PEERS) and transports stay
     as ROS sets them. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="quav_network_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>10000000</nanosec></heartbeatPeriod>
      <nackResponseDelay><sec>0</sec><nanosec>0</nanosec></nackResponseDelay>
    </times>
  </data_writer>
  <data_reader profile_name="quav_network_reader" is_default_profile="true">
    <times>
      <heartbeatResponseDelay><sec>0</sec><nanosec>0</nanosec></heartbeatResponseDelay>
    </times>
  </data_reader>
</profiles>

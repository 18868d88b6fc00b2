<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of real-time runs on one host (distributed.timing: realtime): the reliable
     writers' heartbeat every 50 ms instead of Fast DDS's default 3 s. A writer frees what its
     readers have acknowledged only when they answer a heartbeat: at the default, every 3 s each
     reader acknowledges 600 samples at 200 Hz and each writer frees them at once, a burst that
     held up the control loop for a step or more each time (measured: the deadline misses came
     every 3 s; with 50 ms they are gone; 10 ms costs more than it saves). Only the reliability
     protocol's timing is set here: QoS, discovery and transports stay as ROS sets them. Runs
     spread over hosts use lossy_network.xml instead; a profile the user names wins. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="quav_realtime_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

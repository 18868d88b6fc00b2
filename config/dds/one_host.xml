<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of the runs on one host (lockstep and real time): the reliable writers'
     heartbeat every 50 ms instead of Fast DDS's default 3 s. A reader acknowledges samples only
     when a heartbeat asks, so at the default:
     - in real time every 3 s each reader acknowledged 600 samples at 200 Hz and each writer
       freed them at once, a burst that held up the control loop for a step or more each time
       (measured: the deadline misses came every 3 s; with 50 ms they are gone; 10 ms costs
       more than it saves);
     - at the end of every run each node process waits until its last samples are acknowledged
       (so that the recorder has them): up to the next heartbeat, 1.5 s on average; with 50 ms
       the processes end together within a quarter of a second of the last step.
     Only the reliability protocol's timing is set here: QoS, discovery and transports stay as
     ROS sets them. Runs spread over hosts use lossy_network.xml instead; a profile the user
     names wins. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="quav_one_host_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

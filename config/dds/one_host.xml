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
     And each node process's participant announces itself every 0.5 s instead of 3 s: a reader
     started while the run goes (ros2 topic echo, an outside subscriber, RViz) often misses its
     own first announcements' answer and finds the run only at the run's next announcement
     (measured: 0.02-0.4 s or 2.0-2.7 s, about half of each; with 0.5 s at most 0.48 s).
     Only these timings are set here: QoS, the discovery range and the transports stay as ROS
     sets them. Runs spread over hosts use lossy_network.xml instead; a profile the user names
     wins. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="quav_one_host_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="quav_one_host_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>

"""The ROS 2 node runtime of quav-ftc: the lockstep node base and its spin loop
(``lockstep_node``) and the handling of stop signals in node processes (``interrupts``)."""

"""The numerical core of quav-ftc, free of ROS: the scenario schema and its validation
(``config``), frame conventions and rigid-body maths (``rigid_body``), the communication graph
(``graph``), the state layout, the trace layout, the error types, and the compilation of the
numeric kernels (``jit``). Importing it never imports rclpy or a message package; the roles of
quav_sim, quav_controller and quav_fault_detector build on it."""

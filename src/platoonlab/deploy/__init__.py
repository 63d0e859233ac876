"""``platoonlab deploy``: each vehicle a real-time OS process, beacons over UDP (docs/deploy.md).

Modules: wire (beacon format), clock (scheduler), transport (sockets and the scenario's
channel emulated at the receiver), plant_sim (the vehicle model), plant_ros2 (a ROS 2
robot over DDS; ros2/: the messages and a simulated TurtleBot3, behind the ``deploy``
extra), vehicle (one vehicle's loop), launcher (processes and the run folder), logs (what
the processes logged -> the run's arrays and realtime metrics), twin (the twin check),
faults.
"""

"""``platoonlab deploy``: each vehicle a real-time OS process, beacons over UDP (docs/deploy.md).

Modules: wire (beacon format), clock (scheduler), transport (sockets and the scenario's
channel emulated at the receiver), plant_sim (the vehicle model), vehicle (one vehicle's
loop), launcher (processes and the run folder), twin (the twin check), faults.
"""

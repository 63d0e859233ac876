"""ROS 2 over DDS without a ROS installation: Cyclone DDS (PyPI ``cyclonedds``, the
``deploy`` extra) with ROS 2's topic names, type names and CDR encoding (docs/deploy.md)."""

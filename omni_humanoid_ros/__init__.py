"""ROS 2 glue shared by every node: entry point, parameters, QoS, topics, conversions."""

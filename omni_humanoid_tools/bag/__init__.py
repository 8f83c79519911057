"""Bag I/O: the MCAP/rosbag2 writer, reader, metadata, recovery and the recorder node."""

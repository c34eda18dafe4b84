"""Bag and message I/O, pure Python (rosbags, mcap): rosbag2/MCAP bags of Sequences, messages <-> arrays."""

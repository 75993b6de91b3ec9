"""asv_bringup: Mission runner, episode recorder (MCAP, rosbag2 layout) and replay
for the ASV stack.
"""

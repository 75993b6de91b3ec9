"""asv_live: the live view of the ASV stack: a bridge that serves the ROS graph's topics over
the Foxglove WebSocket protocol (Foxglove SDK), and a Foxglove layout for the mission.
"""

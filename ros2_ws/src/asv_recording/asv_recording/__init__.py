"""asv_recording: episode recording of the ASV stack: the MCAP episode writer and reader
(rosbag2 layout, integrity checks), message definitions, and the recorder node.
"""

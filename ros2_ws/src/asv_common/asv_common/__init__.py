"""asv_common: the plumbing every package of the ASV stack shares: config reading and
validation, ROS parameters from config dataclasses, QoS, interface, topic and worker names,
delivery and exact repeats of lockstep messages, SIGINT handling.
"""

"""asv_bringup: Mission runner, replay of recorded episodes and the run report for the
ASV stack.
"""

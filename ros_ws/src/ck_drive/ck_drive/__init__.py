"""Step schedule, scenarios, executors (direct, composed, processes), MCAP recorder and the ckdrive
command line.
"""

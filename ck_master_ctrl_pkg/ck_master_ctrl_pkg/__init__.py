"""Master position controller node and its pure control law (position loop, velocity feedforward,
speed PI, DOB compensation) plus the baseline PID.
"""

"""Shared contract of the drive graph: topics, joint names, frames, QoS, parameters and their
validation, lockstep helpers.
"""

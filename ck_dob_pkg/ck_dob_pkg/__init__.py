"""Disturbance observer node and its pure discrete estimator."""

"""Slave preload force-loop node and its pure control law (fixed or adaptive preload)."""

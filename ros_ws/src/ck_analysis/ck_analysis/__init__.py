"""MCAP replay analysis, metrics, ISO 230-2, error budget, design checks, tuners and the paper
report.
"""

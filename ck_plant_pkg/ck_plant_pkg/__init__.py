"""Plant integrator and cutting-force injector nodes of the CK61250 dual-motor rack drive, with
their pure models.
"""

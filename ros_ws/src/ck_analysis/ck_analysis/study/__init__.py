"""Design studies: grid and Monte Carlo tolerance studies over the drive's parameters (docs/studies.md)."""

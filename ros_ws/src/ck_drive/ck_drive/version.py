"""Version of the ckdrive emulator."""

__version__ = "0.1.0"

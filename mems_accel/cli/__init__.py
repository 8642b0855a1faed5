"""Command-line entry points (console scripts); each module has a ``main``."""

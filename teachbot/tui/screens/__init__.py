"""The teaching app's screens, one per module."""

"""The gti policy: its configuration and model."""

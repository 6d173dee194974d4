"""The reactive policy: its configuration and model."""

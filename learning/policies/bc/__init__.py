"""The bc policy: its configuration and model."""

"""The maxent policy: its configuration and model."""

"""The drqn policy: its configuration and model."""

"""The itbn policy: its configuration and model."""

"""Shared test set-up: ``tests/`` is on ``sys.path`` (pytest puts a conftest's folder there), so the
fixture writers ``greeting_segments`` and ``tea_segments`` import from any test folder."""

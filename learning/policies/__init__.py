"""High-level policies: each one ``configuration_<name>.py`` beside ``modeling_<name>.py``.

``pretrained.py`` holds the contract every policy keeps (:class:`~learning.policies.pretrained.Policy`);
``factory.py`` picks a policy class by the ``type`` field of a model's ``config.json``.
"""

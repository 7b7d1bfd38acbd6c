"""The ``articular`` command: thin wrappers over library verbs."""

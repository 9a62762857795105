"""The files the package ships: templates, schemas, example robots and scenes.

Each is a package of its own mapped by setup.py onto the repository's top-level folder
(``openral_cfg.bundled.templates`` is ``templates/``), so the wheel carries them and an
editable checkout reads the very same folders. Read them through
``openral_cfg.resources``, never through a path relative to the source tree.
"""

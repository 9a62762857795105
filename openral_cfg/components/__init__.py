"""Runtime implementations of the component kinds, one module per kind.

Which class implements a kind is declared by the kind (``openral_cfg/kinds/<kind>.py``,
``runtime = "module:Class"``); ``runtime.component.load_registry()`` fills the registry
from those declarations, so this package lists nothing itself.
"""

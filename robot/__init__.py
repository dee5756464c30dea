"""The autonomy stack: core types, simulator, hardware drivers, perception,
mapping, planning and the runtime that composes them.

Nothing under ``robot`` imports the web layer (``app``) or ``viser``.
"""

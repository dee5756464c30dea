"""Bottom layer: geometry, cameras, messages, configuration, map formats.

Modules here import only the standard library, numpy, scipy, OpenCV and
PyYAML, never another part of the project.
"""

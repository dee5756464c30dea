"""robot/runtime package."""

"""robot/hardware package."""

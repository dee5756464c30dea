"""robot/perception package."""

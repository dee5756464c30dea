"""robot/mapping package."""

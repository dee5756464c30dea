"""robot/planning package."""

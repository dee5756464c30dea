"""robot/sim package."""

"""robot/bench package."""

"""cogskills.execution."""

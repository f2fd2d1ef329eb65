"""cogskills.interpretation."""

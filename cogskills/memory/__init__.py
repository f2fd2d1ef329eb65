"""cogskills.memory."""

"""cogskills.reports."""

"""memory_db package."""

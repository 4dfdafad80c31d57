"""Online commands (forest, fly): see issue 3."""

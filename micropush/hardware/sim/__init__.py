"""hardware/sim."""

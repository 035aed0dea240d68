"""Fixed guidance policies (PN, straight-line tracking, optimal) and the minimum-time reference."""

"""What is made from a run's outputs: worn profiles along sections and pictures (one helper,
pictures.py, writes every PNG). Reads files the run wrote; uses model/ for geometry only."""

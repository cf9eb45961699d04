"""Running a built scene: stepping in chunks with the guards after each, outputs (ParaView series,
stats.csv, sections), checkpoints and resume, the progress bar. Uses model/; nothing above it."""

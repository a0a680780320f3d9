// tests of the volume module: source (written in this change)

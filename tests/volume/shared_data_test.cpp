// tests of the volume module: shared_data (written in this change)

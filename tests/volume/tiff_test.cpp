// tests of the volume module: tiff (written in this change)

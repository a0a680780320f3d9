// tests of the volume module: nrrd (written in this change)

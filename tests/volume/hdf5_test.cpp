// tests of the volume module: hdf5 (written in this change)

// tests of the volume module: nifti (written in this change)

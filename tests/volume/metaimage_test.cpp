// tests of the volume module: metaimage (written in this change)

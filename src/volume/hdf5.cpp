// Placeholder until the hdf5 reader lands (being written in this change).
#include "formats.hpp"

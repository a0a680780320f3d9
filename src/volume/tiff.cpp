// Placeholder until the tiff reader lands (being written in this change).
#include "formats.hpp"

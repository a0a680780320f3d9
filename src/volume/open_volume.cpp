#include "tamr/volume/open_volume.hpp"

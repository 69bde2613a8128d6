#include "terrain_fast.vert"

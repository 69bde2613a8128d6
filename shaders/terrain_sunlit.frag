#version 330
// The fast terrain in full sun: no shadow tap (see terrain_fast_shading.glsl).
#define SUNLIT
#include "terrain_fast_shading.glsl"

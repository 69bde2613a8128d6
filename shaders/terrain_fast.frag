#version 330
#include "terrain_fast_shading.glsl"

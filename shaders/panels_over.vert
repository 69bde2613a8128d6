#include "post.vert"

#include "bench_shapes.h"

#include "database/map_image.h"

#include <gtest/gtest.h>

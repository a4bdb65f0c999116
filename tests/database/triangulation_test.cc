#include "database/triangulation.h"

#include <gtest/gtest.h>

#include "database/isomap.h"

#include <gtest/gtest.h>

#include "database/triangulation.h"

namespace efase::database {}  // namespace efase::database

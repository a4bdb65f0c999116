#include "database/isomap.h"

namespace efase::database {}  // namespace efase::database

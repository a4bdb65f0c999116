#include "database/map_image.h"

namespace efase::database {}  // namespace efase::database

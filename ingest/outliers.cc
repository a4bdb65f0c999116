#include "ingest/outliers.h"

namespace efase::ingest {}  // namespace efase::ingest

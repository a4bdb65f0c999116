#include "ingest/gap_fill.h"

namespace efase::ingest {}  // namespace efase::ingest

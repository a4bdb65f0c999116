namespace efase::ingest {}  // namespace efase::ingest

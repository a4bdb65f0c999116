namespace efase::database {}  // namespace efase::database

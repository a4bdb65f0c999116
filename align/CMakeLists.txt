efase_add_library(align
  SOURCES
    alignment.cc
    phone_set.cc
    formats.cc
    festival_labels.cc
    htk_labels.cc
    json_alignment.cc
    textgrid.cc
    emotion_modifiers.cc
  PUBLIC_DEPS efase::base
  PRIVATE_DEPS nlohmann_json::nlohmann_json
)

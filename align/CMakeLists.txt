find_package(PkgConfig REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(FFTW REQUIRED IMPORTED_TARGET fftw3f)

efase_add_library(align
  SOURCES
    alignment.cc
    phone_set.cc
    phone_features.cc
    formats.cc
    festival_labels.cc
    htk_labels.cc
    json_alignment.cc
    textgrid.cc
    emotion_modifiers.cc
    corrections.cc
    audio.cc
    spectrogram.cc
    speech.cc
  PUBLIC_DEPS efase::base
  PRIVATE_DEPS nlohmann_json::nlohmann_json PkgConfig::SNDFILE PkgConfig::FFTW
)

# The audio test writes its WAV fixtures with libsndfile.
find_package(PkgConfig REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)

efase_add_test(align
  SOURCES
    alignment_test.cc
    labels_test.cc
    textgrid_test.cc
    emotion_modifiers_test.cc
    corrections_test.cc
    audio_test.cc
    phone_features_test.cc
    speech_test.cc
    auto_align_test.cc
    silence_edges_test.cc
    boundary_corrections_test.cc
  DEPS efase::align efase_test_voices PkgConfig::SNDFILE
)

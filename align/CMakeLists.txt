find_package(PkgConfig REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(FFTW REQUIRED IMPORTED_TARGET fftw3f)
# The automatic aligner: Sphinx's feature front end (sphinxbase) and a resampler (libsamplerate).
pkg_check_modules(SPHINXBASE REQUIRED IMPORTED_TARGET sphinxbase)
pkg_check_modules(SAMPLERATE REQUIRED IMPORTED_TARGET samplerate)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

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
    festival_process.cc
    pronounce.cc
    acoustic_model.cc
    features.cc
    acoustic_scores.cc
    viterbi.cc
    silence_edges.cc
    auto_align.cc
    boundary_accuracy.cc
    boundary_corrections.cc
  PUBLIC_DEPS efase::base
  PRIVATE_DEPS nlohmann_json::nlohmann_json PkgConfig::SNDFILE PkgConfig::FFTW
               PkgConfig::SPHINXBASE PkgConfig::SAMPLERATE Eigen3::Eigen
)

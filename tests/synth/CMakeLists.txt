efase_add_test(synth
  SOURCES
    small_library.cc
    search_test.cc
    concatenate_test.cc
    synthesizer_test.cc
  DEPS efase::synth efase_test_model
)

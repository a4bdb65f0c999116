efase_add_test(align
  SOURCES
    alignment_test.cc
    labels_test.cc
    textgrid_test.cc
    emotion_modifiers_test.cc
  DEPS efase::align
)

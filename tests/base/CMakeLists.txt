efase_add_test(base SOURCES text_test.cc status_test.cc DEPS efase::base)

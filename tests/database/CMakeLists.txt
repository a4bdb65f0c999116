efase_add_test(database SOURCES store_test.cc DEPS efase::database)

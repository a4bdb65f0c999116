efase_add_test(sim SOURCES face_test.cc session_test.cc actors_test.cc stream_server_test.cc natnet_server_test.cc
  DEPS efase::sim)

efase_add_test(face
  SOURCES mesh_test.cc deformation_test.cc correspondence_test.cc gltf_test.cc blendshapes_test.cc
  DEPS efase::face
)
efase_add_test(face_sim SOURCES sim_face_test.cc DEPS efase::face efase::sim efase_test_sim)

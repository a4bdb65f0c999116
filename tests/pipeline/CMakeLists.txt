# The jobs: rebuilds (full and incremental), folder and watch-folder ingest, face models,
# automatic alignment at ingest; the store's suites run on both engines.
efase_add_test(pipeline POSTGRES
  SOURCES
    rebuild_test.cc
    folder_ingest_test.cc
    face_models_test.cc
    auto_alignments_test.cc
  DEPS efase::pipeline efase_test_engines efase::sim
)

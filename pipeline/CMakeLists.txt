# The jobs that combine the modules: importing sessions, folders and watch folders (with cleaning
# and automatic alignment), the incremental rebuild of the motion model, picking and drawing on
# the stored maps, face models and their exports, pictures and reports.
efase_add_library(pipeline
  SOURCES
    import_items.cc
    take_steps.cc
    importer.cc
    folder_ingest.cc
    auto_alignments.cc
    rebuild.cc
    rebuild_maps.cc
    actor_maps.cc
    motion_model.cc
    face_models.cc
    pictures.cc
    reports.cc
  PUBLIC_DEPS efase::store efase::database efase::ingest efase::align efase::face efase::devices
  PRIVATE_DEPS Threads::Threads
)

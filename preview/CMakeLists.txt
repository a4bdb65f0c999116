find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
efase_add_library(preview
  SOURCES
    events.cc
    change_feed.cc
    jobs.cc
    stage.cc
    synth_session.cc
    http_common.cc
    rebuild_job.cc
    audio_views.cc
    alignment_edit.cc
    editor_routes.cc
    map_cache.cc
    video_routes.cc
    map_routes.cc
    synth_routes.cc
    face_routes.cc
    server.cc
  PUBLIC_DEPS efase::synth efase::database efase::ingest efase::devices nlohmann_json::nlohmann_json
  PRIVATE_DEPS efase::sim efase::align PkgConfig::HTTPLIB Threads::Threads
)
# The UI folder the server serves by default: this source tree's preview/web.
set_source_files_properties(server.cc PROPERTIES
  COMPILE_DEFINITIONS "EFASE_WEB_ROOT=\"${CMAKE_CURRENT_SOURCE_DIR}/web\"")

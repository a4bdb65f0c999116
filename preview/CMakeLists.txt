# The transport: Boost.Asio and Beast's HTTP parser (header-only; only http_server.cc includes
# them).
find_package(Boost 1.74 REQUIRED)
efase_add_library(preview
  SOURCES
    events.cc
    change_feed.cc
    jobs.cc
    stage.cc
    synth_session.cc
    http_text.cc
    http_server.cc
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
  PUBLIC_DEPS efase::synth efase::pipeline efase::store efase::database efase::ingest efase::devices nlohmann_json::nlohmann_json
  PRIVATE_DEPS efase::sim efase::align Boost::boost Threads::Threads
)
# The UI folder the server serves by default: this source tree's preview/web.
set_source_files_properties(server.cc PROPERTIES
  COMPILE_DEFINITIONS "EFASE_WEB_ROOT=\"${CMAKE_CURRENT_SOURCE_DIR}/web\"")

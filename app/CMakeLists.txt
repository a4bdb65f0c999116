add_executable(efase main.cc file_commands.cc device_commands.cc sim_commands.cc store_commands.cc align_commands.cc db_commands.cc synth_commands.cc serve_commands.cc face_commands.cc)
target_link_libraries(efase PRIVATE efase::devices efase::sim efase::database efase::ingest efase::align efase::synth efase::face efase::preview CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)

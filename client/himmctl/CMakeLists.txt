add_executable(himmctl
  main.cc
  context.cc
  format.cc
  progress.cc
  status_command.cc
  episodes_list_command.cc
  episodes_show_command.cc
  episodic_command.cc
  episodes_delete_command.cc
  observations_show_command.cc
  ingest_command.cc
  export_command.cc
  map_command.cc
  query_command.cc
  rules_command.cc)
target_compile_definitions(himmctl PRIVATE HIMM_VERSION="${PROJECT_VERSION}")
target_link_libraries(himmctl PRIVATE himm_client himm_common CLI11::CLI11 nlohmann_json::nlohmann_json)
install(TARGETS himmctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(himmctl
  main.cc
  context.cc
  format.cc
  progress.cc
  decompose_command.cc
  episodes_delete_command.cc
  episodes_list_command.cc
  episodes_show_command.cc
  export_command.cc
  frontiers_prune_command.cc
  import_bag_command.cc
  ingest_command.cc
  map_render_command.cc
  map_show_command.cc
  objects_command.cc
  observations_show_command.cc
  query_command.cc
  recall_command.cc
  rules_delete_command.cc
  rules_export_command.cc
  rules_extract_command.cc
  rules_extraction_command.cc
  rules_import_command.cc
  rules_list_command.cc
  rules_query_command.cc
  rules_show_command.cc
  rules_validate_command.cc
  status_command.cc
  backup_command.cc
  watch_command.cc)
target_compile_definitions(himmctl PRIVATE HIMM_VERSION="${PROJECT_VERSION}")
target_link_libraries(himmctl PRIVATE himm_client himm_bridge himm_common CLI11::CLI11
  nlohmann_json::nlohmann_json yaml-cpp)
install(TARGETS himmctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT tools)

add_subdirectory(engine)
add_subdirectory(mapstore)
add_subdirectory(server)
add_subdirectory(integration)

# Debian packages (docs/sdk.md, "Debian packages"): in the build directory,
#   cpack -G DEB
# makes himmd (the server, its unit, the example configuration, a `himm` system user made on
# install), himm-tools (himmctl, himm-sim, himm-keystore), himm-recorder (for robots: the
# recorder, its unit and an example configuration) and libhimm-client-dev (the SDK),
# installed under /usr with the configuration in /etc/himm.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME himm)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_CONTACT "himm maintainers <himm@localhost>")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_INSTALL_PREFIX /usr)  # what install scripts see as CMAKE_INSTALL_PREFIX
# Install with DESTDIR, so that install scripts see the real prefix (/usr), not the staging
# directory (deploy/install_unit.cmake writes the unit's paths from it).
set(CPACK_SET_DESTDIR ON)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL server tools recorder dev)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_COMPRESSION_TYPE gzip)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
# Runtime library dependencies from the binaries themselves (dpkg-shlibdeps).
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)

set(CPACK_DEBIAN_SERVER_PACKAGE_NAME himmd)
set(CPACK_COMPONENT_SERVER_DESCRIPTION
    "himm memory server: episodes, maps and rules in SQLite, served over DDS")
set(CPACK_DEBIAN_SERVER_PACKAGE_DEPENDS "adduser")
set(CPACK_DEBIAN_SERVER_PACKAGE_CONTROL_EXTRA
    "${CMAKE_CURRENT_LIST_DIR}/debian/postinst;${CMAKE_CURRENT_LIST_DIR}/debian/prerm;${CMAKE_CURRENT_LIST_DIR}/debian/postrm")
set(CPACK_DEBIAN_SERVER_PACKAGE_CONTROL_STRICT_PERMISSION ON)

set(CPACK_DEBIAN_TOOLS_PACKAGE_NAME himm-tools)
set(CPACK_COMPONENT_TOOLS_DESCRIPTION "himm tools: himmctl (admin CLI), himm-sim, himm-keystore")
set(CPACK_DEBIAN_TOOLS_PACKAGE_DEPENDS "openssl")

set(CPACK_DEBIAN_RECORDER_PACKAGE_NAME himm-recorder)
set(CPACK_COMPONENT_RECORDER_DESCRIPTION
    "himm-recorder: a ROS 2 robot's camera, /tf and detections streamed into himmd")

set(CPACK_DEBIAN_DEV_PACKAGE_NAME libhimm-client-dev)
set(CPACK_COMPONENT_DEV_DESCRIPTION
    "himm SDK: libhimm_client and libhimm_agent, headers, CMake package, pkg-config")
# What find_package(himm) and the headers need at build time.
set(CPACK_DEBIAN_DEV_PACKAGE_DEPENDS
    "libfastrtps-dev, libfastcdr-dev, libeigen3-dev, libopencv-dev, libdeflate-dev, nlohmann-json3-dev, libprotobuf-dev, libspdlog-dev")

include(CPack)

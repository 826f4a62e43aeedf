# Writes HIMM_UNIT_NAME.service (himmd, himm-recorder) for the prefix it is installed to (run by `cmake --install` and by
# CPack through install(SCRIPT)): ExecStart in PREFIX/bin; the configuration in /etc/himm
# for a /usr prefix (a Debian package), PREFIX/etc/himm otherwise. HIMM_UNIT_TEMPLATE and
# HIMM_DOCDIR_NAME are set by the install(CODE) before it, with HIMM_UNIT_NAME.
set(prefix "${CMAKE_INSTALL_PREFIX}")
if(prefix STREQUAL "/usr")
  set(etc "/etc")
else()
  set(etc "${prefix}/etc")
endif()
file(READ "${HIMM_UNIT_TEMPLATE}" unit)
string(REPLACE "@CMAKE_INSTALL_FULL_BINDIR@" "${prefix}/bin" unit "${unit}")
string(REPLACE "@CMAKE_INSTALL_FULL_SYSCONFDIR@" "${etc}" unit "${unit}")
string(REPLACE "@CMAKE_INSTALL_FULL_DOCDIR@" "${prefix}/${HIMM_DOCDIR_NAME}" unit "${unit}")
set(dest "$ENV{DESTDIR}${prefix}/lib/systemd/system/${HIMM_UNIT_NAME}.service")
message(STATUS "Installing: ${dest}")
file(WRITE "${dest}" "${unit}")
list(APPEND CMAKE_INSTALL_MANIFEST_FILES "${dest}")

# What `cmake --install` puts where (GNUInstallDirs), and the CMake package that lets a robot's
# project write find_package(neuropose CONFIG REQUIRED) and link neuropose::client.
include(CMakePackageConfigHelpers)

install(TARGETS neuroposed neuropose RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS neuropose_client EXPORT neuroposeTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(FILES ${PROJECT_SOURCE_DIR}/client/include/neuropose/client.h
  ${NEUROPOSE_VERSION_DIR}/neuropose/version.h
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/neuropose)
# The wire messages the client header exposes (Result::message), generated from the one proto.
install(FILES ${NEUROPOSE_GENERATED_DIR}/neuropose/v1/pose_service.pb.h
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/neuropose/v1)
install(FILES ${PROJECT_SOURCE_DIR}/proto/neuropose/v1/pose_service.proto
  DESTINATION ${CMAKE_INSTALL_DATADIR}/neuropose/proto/neuropose/v1)
# Installed binaries find these under PREFIX/share/neuropose (base/install_layout.h).
# A training run's checkpoint (training/) is not part of a model.
install(DIRECTORY ${PROJECT_SOURCE_DIR}/models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/neuropose/models
  PATTERN checkpoint EXCLUDE)
# The default config: PREFIX/etc/neuropose, except that a /usr install (the Debian package)
# puts it in /etc, as Debian's policy and the systemd unit expect. Decided when installing,
# since cpack installs this build with the prefix /usr.
install(CODE "
  if(CMAKE_INSTALL_PREFIX STREQUAL \"/usr\")
    set(neuropose_config_dir /etc/neuropose)
  else()
    set(neuropose_config_dir \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_SYSCONFDIR}/neuropose\")
  endif()
  file(INSTALL DESTINATION \"\${neuropose_config_dir}\" TYPE FILE
    FILES \"${PROJECT_SOURCE_DIR}/deploy/systemd/neuroposed.json\")
")
install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/neuroposed.service
  DESTINATION lib/systemd/system)  # not multiarch: systemd looks in /usr/lib

set(NEUROPOSE_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/neuropose)
install(EXPORT neuroposeTargets NAMESPACE neuropose:: DESTINATION ${NEUROPOSE_CMAKE_DIR})
configure_package_config_file(neuroposeConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/neuroposeConfig.cmake INSTALL_DESTINATION ${NEUROPOSE_CMAKE_DIR})
# 0.x: a minor version may change the API.
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/neuroposeConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/neuroposeConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/neuroposeConfigVersion.cmake DESTINATION ${NEUROPOSE_CMAKE_DIR})

# `cpack -G DEB` in the build folder: neuropose_<version>_amd64.deb with the daemon, the CLI,
# the client library and headers, the models, /etc/neuropose, the systemd unit and a system
# user; its dependencies are read off the binaries by dpkg-shlibdeps (dpkg-dev).
set(CPACK_PACKAGE_NAME neuropose)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR neuropose)
set(CPACK_PACKAGE_CONTACT "neuropose <neuropose@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
  "neuromorphic object pose estimation service (neuroposed), CLI and C++ client library")
set(CPACK_PACKAGE_DESCRIPTION "neuroposed serves robust PnP (NeuroPnP on CPU or an emulated
Intel Loihi 2, and classical OpenCV baselines) and event-camera pose estimation (SPose) over
gRPC, with a shared access queue and Prometheus metrics. The package also holds the neuropose
command line and libneuropose-client with its CMake package.")
set(CPACK_GENERATOR DEB)
# Installed with DESTDIR and the prefix /usr, so that the config lands in /etc (above).
set(CPACK_SET_DESTDIR ON)
set(CPACK_INSTALL_PREFIX /usr)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# The user (postinst) is made with useradd from `passwd`, which every Debian system has.
set(CPACK_DEBIAN_PACKAGE_DEPENDS "passwd")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
  ${CMAKE_CURRENT_SOURCE_DIR}/debian/conffiles ${CMAKE_CURRENT_SOURCE_DIR}/debian/postinst)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)

# The package installed with apt in a fresh debootstrap root and serving (needs root, network
# to the mirror; skips otherwise). NEUROPOSE_DEB_ROOT_CACHE keeps the pristine root.
add_test(NAME deb_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/deb_test.sh ${PROJECT_BINARY_DIR})
set_tests_properties(deb_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900 RUN_SERIAL ON)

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
install(DIRECTORY ${PROJECT_SOURCE_DIR}/models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/neuropose/models)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/neuroposed.json
  DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/neuropose)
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

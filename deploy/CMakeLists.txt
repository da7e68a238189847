# Tests of the deployment: the local cluster behind nginx, the Kubernetes manifests, the
# systemd unit, the image, and the operator's dashboard and alert rules.
add_test(NAME deploy_cluster_test
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/cluster_test.sh $<TARGET_FILE:neuroposed>
    $<TARGET_FILE:neuropose>)
set_tests_properties(deploy_cluster_test PROPERTIES TIMEOUT 240)

add_test(NAME deploy_dashboard_test
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/dashboard_test.sh $<TARGET_FILE:neuroposed>
    $<TARGET_FILE:neuropose>)
set_tests_properties(deploy_dashboard_test PROPERTIES TIMEOUT 180)

# The Kubernetes manifests (deploy/k8s), offline: rendered with kubectl kustomize, validated against
# the API schemas and types, invariants checked, broken manifests rejected. Needs kubectl, node,
# npm (the first run installs the validator's packages into the build tree) and openssl.
add_test(NAME deploy_k8s_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/k8s_test.sh)
set_tests_properties(deploy_k8s_test PROPERTIES
  ENVIRONMENT NEUROPOSE_BUILD_DIR=${PROJECT_BINARY_DIR}
  TIMEOUT 300)

# The systemd unit (deploy/systemd), without a running systemd: systemd-analyze verify (broken
# variants must be reported), the offline exposure score, and the host config.
add_test(NAME deploy_systemd_test
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/systemd_test.sh $<TARGET_FILE:neuroposed>)
set_tests_properties(deploy_systemd_test PROPERTIES
  ENVIRONMENT NEUROPOSE_BUILD_DIR=${PROJECT_BINARY_DIR}
  SKIP_RETURN_CODE 77
  TIMEOUT 120)

# The Containerfile's build stage copies every source folder the daemon's build reads.
add_test(NAME deploy_containerfile_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/containerfile_test.sh)
set_tests_properties(deploy_containerfile_test PROPERTIES TIMEOUT 30)

# The registry-free image (deploy/image/build-rootfs.sh): debootstrap from the apt mirror, umoci,
# then the image started in namespaces with chroot and used over loopback. Needs root, debootstrap
# and umoci; skips (77) when not root or when the mirror cannot be reached. Set
# NEUROPOSE_IMAGE_CACHE=DIR in the environment to reuse the base root file system across runs.
add_test(NAME deploy_image_test
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/image_test.sh $<TARGET_FILE:neuroposed>
    $<TARGET_FILE:neuropose>)
set_tests_properties(deploy_image_test PROPERTIES
  ENVIRONMENT NEUROPOSE_BUILD_DIR=${PROJECT_BINARY_DIR}
  SKIP_RETURN_CODE 77
  TIMEOUT 900)

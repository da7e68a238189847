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

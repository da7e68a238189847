# The SPose trainer (libtorch, Debian's libtorch-dev): built only with -DNEUROPOSE_TRAINING=ON
# (tools/setup.sh train). Nothing else in the project depends on torch.
find_package(Torch REQUIRED CONFIG)
add_executable(neuropose_train_spose train_spose_main.cc spose_module.cc simulated_dataset.cc)
# SYSTEM: torch's headers are not held to the project's warnings.
target_include_directories(neuropose_train_spose SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_link_libraries(neuropose_train_spose PRIVATE neuropose_spose neuropose_sim neuropose_io
  ${TORCH_LIBRARIES} absl::flags absl::flags_parse absl::strings)

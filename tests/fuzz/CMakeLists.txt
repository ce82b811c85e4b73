# libFuzzer targets (MVR_BUILD_FUZZERS, off by default; clang only): fuzz_<target> reads each
# input as one kind of file (tests/fuzz/fuzz_loader.cpp). Run them with scripts/fuzz.sh; seed
# corpora are in tests/fuzz/corpus/<target>/.
set(MVR_FUZZ_TARGETS nifti nifti_gz nrrd seg_nrrd metaimage vti stack_png stack_tiff dicom
    dicom_seg labels tf scene)
foreach(t ${MVR_FUZZ_TARGETS})
  add_executable(fuzz_${t} fuzz_loader.cpp)
  target_compile_definitions(fuzz_${t} PRIVATE MVR_FUZZ_TARGET="${t}")
  target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${t} PRIVATE mvr_scene mvr_loaders mvr_dicom mvr_tf mvr_base)
endforeach()
